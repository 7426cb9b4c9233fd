#include "core/record_io.h"

#include <gtest/gtest.h>

#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

EmbedRecord SmallRecord() {
  WatermarkParams p;
  p.bits = 16;
  p.freq_usage = 10;
  p.prng = PrngMode::kPaper;
  auto r = Embed(testing::WavySheet(1500, 11), "secret", p);
  EXPECT_TRUE(r.ok());
  return std::move(r->record);
}

TEST(RecordIoTest, RoundTripKeepsEverythingButTheHash) {
  const EmbedRecord rec = SmallRecord();
  auto bytes = SerializeRecord(rec, /*with_bases=*/true);
  ASSERT_TRUE(bytes.ok());
  auto back = ParseRecord(*bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->params.bits, 16);
  EXPECT_EQ(back->params.prng, PrngMode::kPaper);
  EXPECT_EQ(back->frame.axes, rec.frame.axes);
  EXPECT_EQ(back->frame.eigenvalues, rec.frame.eigenvalues);
  EXPECT_EQ(back->diagonal, rec.diagonal);
  EXPECT_EQ(back->original_digest, rec.original_digest);
  EXPECT_EQ(back->marked_digest, rec.marked_digest);
  EXPECT_EQ(back->patches, rec.patches);
  ASSERT_EQ(back->bases.size(), rec.bases.size());
  for (size_t k = 0; k < rec.bases.size(); ++k) {
    EXPECT_EQ(back->bases[k].vectors, rec.bases[k].vectors);
    EXPECT_EQ(back->bases[k].eigenvalues, rec.bases[k].eigenvalues);
  }
  const Sha1Digest zero{};
  EXPECT_EQ(back->watermark_hash, zero);
  // The secret hash never appears in the bytes.
  const std::string h(reinterpret_cast<const char*>(rec.watermark_hash.data()), 20);
  EXPECT_EQ(bytes->find(h), std::string::npos);
}

TEST(RecordIoTest, StreamedRecordIsByteIdentical) {
  const EmbedRecord rec = SmallRecord();
  auto whole = SerializeRecord(rec, true);
  ASSERT_TRUE(whole.ok());
  std::string streamed;
  int sink_calls = 0;
  EmbedRecord layout_only = rec;
  layout_only.bases.clear();
  Status s = WriteRecordWithBases(
      layout_only, [&](size_t k) -> Result<PatchBasis> { return rec.bases[k]; },
      [&](std::string_view bytes) {
        ++sink_calls;
        streamed.append(bytes);
        return Status::Ok();
      });
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(streamed, *whole);
  EXPECT_GT(sink_calls, static_cast<int>(rec.patches.size()));
  // A failing source or sink stops the stream with its error.
  EXPECT_EQ(WriteRecordWithBases(layout_only, [](size_t) -> Result<PatchBasis> { return DataLoss("gone"); },
                                 [](std::string_view) { return Status::Ok(); })
                .code(),
            StatusCode::kDataLoss);
}

TEST(RecordIoTest, WithoutBasesIsSmallAndParses) {
  const EmbedRecord rec = SmallRecord();
  auto with = SerializeRecord(rec, true);
  auto without = SerializeRecord(rec, false);
  ASSERT_TRUE(with.ok() && without.ok());
  EXPECT_LT(without->size() * 10, with->size());
  auto back = ParseRecord(*without);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->bases.empty());
}

TEST(RecordIoTest, AnyFlippedByteIsDetected) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  for (size_t pos : {size_t{9}, bytes->size() / 2, bytes->size() - 1}) {
    std::string bad = *bytes;
    bad[pos] ^= 0x40;
    EXPECT_EQ(ParseRecord(bad).status().code(), StatusCode::kDataLoss) << pos;
  }
  EXPECT_EQ(ParseRecord(bytes->substr(0, bytes->size() - 5)).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(ParseRecord("short").status().code(), StatusCode::kDataLoss);
}

TEST(RecordIoTest, UnsupportedVersionIsRefusedByName) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  std::string body = bytes->substr(0, bytes->size() - 32);
  body[8] = 9;  // version field follows the 8 magic bytes
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), 32);
  auto r = ParseRecord(body);
  ASSERT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("version 9"), std::string::npos);
}

TEST(RecordIoTest, HugeDeclaredCountFailsWithoutAllocating) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  // Rewrite the patch count to 2^32-1 and fix the checksum: parsing must stop
  // at the bounds check, not try to allocate.
  std::string body = bytes->substr(0, bytes->size() - 32);
  const size_t patch_count_at = 8 + 4 + 4 + 4 * 3 + 8 + 4 * 2 + 3 + 8 + 15 * 8 + 8 + 8 + 64;
  const uint32_t huge = 0xffffffffu;
  std::memcpy(&body[patch_count_at], &huge, 4);
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), 32);
  EXPECT_EQ(ParseRecord(body).status().code(), StatusCode::kDataLoss);
}

TEST(RecordIoTest, EigenvaluesOnlyBasesRoundTrip) {
  // Regression: the server escrows eigenvalues without vectors (0-row
  // matrices); copying their empty data used to pass memcpy a null pointer.
  EmbedRecord rec = SmallRecord();
  for (auto& b : rec.bases) b.vectors.resize(0, b.eigenvalues.size());
  auto bytes = SerializeRecord(rec, true);
  ASSERT_TRUE(bytes.ok());
  auto back = ParseRecord(*bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->bases[0].eigenvalues, rec.bases[0].eigenvalues);
  EXPECT_EQ(back->bases[0].vectors.size(), 0);
}

TEST(RecordIoTest, BasisRoundTripAndCorruption) {
  const EmbedRecord rec = SmallRecord();
  const std::string bytes = SerializeBasis(rec.bases[0]);
  auto back = ParseBasis(bytes);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->vectors, rec.bases[0].vectors);
  EXPECT_EQ(back->null_dimension, rec.bases[0].null_dimension);
  std::string bad = bytes;
  bad[bytes.size() / 2] ^= 1;
  EXPECT_EQ(ParseBasis(bad).status().code(), StatusCode::kDataLoss);
}

}  // namespace
}  // namespace pointmark
