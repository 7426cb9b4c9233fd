#include "core/record_io.h"

#include <gtest/gtest.h>

#include <cstring>
#include <thread>
#include <vector>

#include "core/io/cloud_io.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

EmbedRecord SmallRecord() {
  WatermarkParams p;
  p.bits = 16;
  p.freq_usage = 10;
  p.prng = PrngMode::kPaper;
  EmbedOptions options;
  options.copy_nonce = CopyNonce{1, 2, 3};
  auto r = Embed(testing::WavySheet(1500, 11), "secret", p, options);
  EXPECT_TRUE(r.ok());
  return std::move(r->record);
}

// Bytes of a version-2 record before the patch count: magic, version, flags,
// the parameters, the copy nonce, the frame, l, N and the two digests.
constexpr size_t kPrngAt = 8 + 4 + 4 + 4 * 3 + 8 + 4 * 2;
constexpr size_t kPatchCountAt = kPrngAt + 3 + 8 + 16 + 15 * 8 + 8 + 8 + 64;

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
  EXPECT_EQ(back->copy_nonce, rec.copy_nonce);
  EXPECT_EQ((*bytes)[8], 2);  // the version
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

std::string TempPath(const std::string& name) {
  return ::testing::TempDir() + "/record_io_" + name;
}

TEST(RecordIoTest, FileWriterMatchesSerializeWhateverTheOrder) {
  const EmbedRecord rec = SmallRecord();
  ASSERT_GE(rec.patches.size(), 2u);
  auto whole = SerializeRecord(rec, true);
  ASSERT_TRUE(whole.ok());
  // Created from the layout alone, as Embed's layout sink sees it.
  EmbedRecord layout = rec;
  layout.bases.clear();
  layout.marked_digest = {};
  const std::string path = TempPath("writer");
  auto writer = RecordFileWriter::Create(path, layout);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  // Last patch first, from two threads at once.
  std::vector<Status> results(rec.patches.size());
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < rec.patches.size(); i += 2) {
        const size_t k = rec.patches.size() - 1 - i;
        results[k] = writer->WriteBasis(k, rec.bases[k]);
      }
    });
  }
  for (auto& th : threads) th.join();
  for (const Status& s : results) ASSERT_TRUE(s.ok()) << s.ToString();
  auto size = writer->Finish(rec);
  ASSERT_TRUE(size.ok()) << size.status().ToString();
  EXPECT_EQ(*size, static_cast<int64_t>(whole->size()));
  auto written = ReadFileToString(path);
  ASSERT_TRUE(written.ok());
  EXPECT_TRUE(*written == *whole);
  EXPECT_EQ(writer->Finish(rec).status().code(), StatusCode::kFailedPrecondition);
}

TEST(RecordIoTest, FileWriterRefusesWrongShapesMissingBasesAndOtherLayouts) {
  const EmbedRecord rec = SmallRecord();
  const std::string path = TempPath("writer_errors");
  auto writer = RecordFileWriter::Create(path, rec);
  ASSERT_TRUE(writer.ok());
  PatchBasis wrong = rec.bases[0];
  wrong.vectors.conservativeResize(wrong.vectors.rows(), wrong.vectors.cols() - 1);
  EXPECT_EQ(writer->WriteBasis(0, wrong).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(writer->WriteBasis(rec.patches.size(), rec.bases[0]).code(),
            StatusCode::kInvalidArgument);
  ASSERT_TRUE(writer->WriteBasis(0, rec.bases[0]).ok());
  const Status missing = writer->Finish(rec).status();
  EXPECT_EQ(missing.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(missing.message().find("patch 1"), std::string::npos) << missing.message();
  for (size_t k = 1; k < rec.patches.size(); ++k)
    ASSERT_TRUE(writer->WriteBasis(k, rec.bases[k]).ok());
  EmbedRecord other = rec;
  other.patches[0].pop_back();
  EXPECT_EQ(writer->Finish(other).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(writer->Finish(rec).ok());
  EXPECT_FALSE(RecordFileWriter::Create(TempPath("no_such_dir/r"), rec).ok());
}

TEST(RecordIoTest, ViewKeepsBasesInTheBytesAndDecodesThemExactly) {
  const EmbedRecord rec = SmallRecord();
  auto bytes = SerializeRecord(rec, true);
  ASSERT_TRUE(bytes.ok());
  auto view = ParseRecordView(*bytes);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  EXPECT_TRUE(view->record.bases.empty());
  EXPECT_EQ(view->record.patches, rec.patches);
  ASSERT_EQ(view->bases.size(), rec.patches.size());
  for (size_t k = 0; k < rec.patches.size(); ++k) {
    const std::string_view body = view->bases[k];
    // Not a copy: a slice of the parsed bytes.
    EXPECT_GE(body.data(), bytes->data());
    EXPECT_LE(body.data() + body.size(), bytes->data() + bytes->size());
    auto basis = ParseRecordBasis(body);
    ASSERT_TRUE(basis.ok()) << basis.status().ToString();
    EXPECT_EQ(basis->vectors, rec.bases[k].vectors);
    EXPECT_EQ(basis->eigenvalues, rec.bases[k].eigenvalues);
    EXPECT_EQ(basis->null_dimension, rec.bases[k].null_dimension);
    EXPECT_EQ(ParseRecordBasis(body.substr(0, body.size() - 1)).status().code(),
              StatusCode::kDataLoss);
    EXPECT_EQ(ParseRecordBasis(std::string(body) + "x").status().code(), StatusCode::kDataLoss);
  }
  auto without = SerializeRecord(rec, false);
  ASSERT_TRUE(without.ok());
  auto layout_only = ParseRecordView(*without);
  ASSERT_TRUE(layout_only.ok());
  EXPECT_TRUE(layout_only->bases.empty());
}

TEST(RecordIoTest, HugeDeclaredBasisFailsWithoutAllocating) {
  const EmbedRecord rec = SmallRecord();
  auto with = SerializeRecord(rec, true);
  auto without = SerializeRecord(rec, false);
  ASSERT_TRUE(with.ok() && without.ok());
  // The first basis starts where the layout ends; declare 2^32-1 rows.
  std::string body = with->substr(0, with->size() - 32);
  const size_t rows_at = without->size() - 32;
  const uint32_t huge = 0xffffffffu;
  std::memcpy(&body[rows_at], &huge, 4);
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), 32);
  EXPECT_EQ(ParseRecordView(body).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(ParseRecord(body).status().code(), StatusCode::kDataLoss);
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

TEST(RecordIoTest, UnverifiedParseLeavesTheChecksumToItsOwnPass) {
  auto bytes = SerializeRecord(SmallRecord(), true);
  ASSERT_TRUE(bytes.ok());
  ASSERT_TRUE(CheckRecordChecksum(*bytes).ok());
  // A flipped bit inside the last basis: the header still parses, unverified,
  // to the same layout; only the checksum pass (and the checked parse) fail.
  std::string bad = *bytes;
  bad[bad.size() - 40] ^= 0x01;
  auto view = ParseRecordViewUnverified(bad);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  EXPECT_EQ(view->record.patches, SmallRecord().patches);
  EXPECT_EQ(view->bases.size(), SmallRecord().patches.size());
  const Status sum = CheckRecordChecksum(bad);
  EXPECT_EQ(sum.code(), StatusCode::kDataLoss);
  EXPECT_NE(sum.message().find("checksum mismatch"), std::string::npos) << sum.ToString();
  EXPECT_EQ(ParseRecordView(bad).status().code(), StatusCode::kDataLoss);
  // The unverified parse still bounds every count by the bytes.
  EXPECT_EQ(ParseRecordViewUnverified(bytes->substr(0, bytes->size() / 2)).status().code(),
            StatusCode::kDataLoss);
  EXPECT_EQ(ParseRecordViewUnverified("short").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(CheckRecordChecksum(std::string(64, 'x')).code(), StatusCode::kInvalidArgument);
}

TEST(RecordIoTest, AnyFlippedByteIsDetected) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  for (size_t pos : {size_t{9}, bytes->size() / 2, bytes->size() - 1}) {
    std::string bad = *bytes;
    bad[pos] ^= 0x40;
    EXPECT_EQ(ParseRecord(bad).status().code(), StatusCode::kDataLoss) << pos;
  }
  EXPECT_EQ(ParseRecord(bytes->substr(0, bytes->size() - 5)).status().code(),
            StatusCode::kDataLoss);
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

// Records of assets escrowed before copies had their own marks have no
// nonce: they are written and read as version 1, byte for byte, and keep the
// paper's H (the fixture made by the build before version 2 is in
// tests/core/copy_test.cc).
TEST(RecordIoTest, RecordWithoutNonceStaysVersionOne) {
  EmbedRecord rec = SmallRecord();
  rec.copy_nonce.reset();
  auto bytes = SerializeRecord(rec, /*with_bases=*/false);
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ((*bytes)[8], 1);
  auto back = ParseRecord(*bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_FALSE(back->copy_nonce.has_value());
  auto again = SerializeRecord(*back, /*with_bases=*/false);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *bytes);
  auto with_nonce = SerializeRecord(SmallRecord(), /*with_bases=*/false);
  ASSERT_TRUE(with_nonce.ok());
  EXPECT_EQ(with_nonce->size(), bytes->size() + 16);
}

TEST(RecordIoTest, HugeDeclaredCountFailsWithoutAllocating) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  // Rewrite the patch count to 2^32-1 and fix the checksum: parsing must stop
  // at the bounds check, not try to allocate.
  std::string body = bytes->substr(0, bytes->size() - 32);
  const size_t patch_count_at = kPatchCountAt;
  const uint32_t huge = 0xffffffffu;
  std::memcpy(&body[patch_count_at], &huge, 4);
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), 32);
  EXPECT_EQ(ParseRecord(body).status().code(), StatusCode::kDataLoss);
}

// Found by the record fuzz target: a record with flag bits set but no patches
// parsed, and serialized back to other bytes (the reader ignored what it did
// not expect). Every field now has one encoding: each variant below, resealed
// with a good checksum, is DATA_LOSS naming the field.
TEST(RecordIoTest, RegressionNonCanonicalRecordsAreRefused) {
  auto bytes = SerializeRecord(SmallRecord(), false);
  ASSERT_TRUE(bytes.ok());
  const std::string good = bytes->substr(0, bytes->size() - 32);
  const size_t flags_at = 12;
  const size_t prng_at = kPrngAt;
  const size_t patch_count_at = kPatchCountAt;
  const auto sealed = [](std::string body) {
    const Sha256Digest sum = Sha256(body);
    return body.append(reinterpret_cast<const char*>(sum.data()), 32);
  };
  const auto expect_refused = [&](const std::string& body, const std::string& what) {
    auto r = ParseRecord(sealed(body));
    ASSERT_EQ(r.status().code(), StatusCode::kDataLoss) << what << ": " << r.status().ToString();
    EXPECT_NE(r.status().message().find(what), std::string::npos) << r.status().ToString();
  };
  ASSERT_TRUE(ParseRecord(sealed(good)).ok());  // the control

  std::string body = good;
  body[flags_at] = 3;
  expect_refused(body, "unknown flags 3");
  body = good;
  body[prng_at + 1] = 2;
  expect_refused(body, "colors is 2, not 0 or 1");
  body = good.substr(0, patch_count_at) + std::string(4, '\0');
  expect_refused(body, "record has no patches");
  // Swap the first two indices of patch 0.
  body = good;
  int32_t first = 0, second = 0;
  std::memcpy(&first, &body[patch_count_at + 8], 4);
  std::memcpy(&second, &body[patch_count_at + 12], 4);
  std::memcpy(&body[patch_count_at + 8], &second, 4);
  std::memcpy(&body[patch_count_at + 12], &first, 4);
  expect_refused(body, "record patch 0 index 1 is");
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

TEST(FeaturesFormatTest, RoundTripsAndRejectsDamageAndOtherOptions) {
  const GlobalRegistrationOptions options;
  auto features = ComputeOriginalFeatures(testing::Blob(4000), options);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  const std::string bytes = SerializeFeatures(*features, options);
  auto back = ParseFeatures(bytes, options);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->points, features->points);
  EXPECT_EQ(back->fpfh, features->fpfh);
  EXPECT_EQ(back->voxel, features->voxel);
  EXPECT_EQ(back->spacing, features->spacing);

  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  EXPECT_EQ(ParseFeatures(flipped, options).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(ParseFeatures(bytes.substr(0, bytes.size() - 7), options).status().code(),
            StatusCode::kDataLoss);
  EXPECT_EQ(ParseFeatures(SerializeBasis(PatchBasis()), options).status().code(),
            StatusCode::kInvalidArgument);  // another format's magic
  GlobalRegistrationOptions other;
  other.voxel_fraction = 0.03;
  const Status s = ParseFeatures(bytes, other).status();
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("voxel_fraction 0.02"), std::string::npos) << s.message();
}

// Version 2 keeps the own-surface offsets; version 1 bytes (written before
// them) still parse, without offsets, and offsets of other projection rules
// are dropped rather than used.
TEST(FeaturesFormatTest, OwnSurfaceOffsetsRoundTripAndVersionOneStillParses) {
  const GlobalRegistrationOptions options;
  const Eigen::MatrixX3d blob = testing::Blob(4000);
  auto features = ComputeOriginalFeatures(blob, options);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  const std::string without = SerializeFeatures(*features, options);
  ASSERT_TRUE(AddOwnSurfaceReference(blob, 1, &*features).ok());
  ASSERT_EQ(features->own_surface_offsets.rows(), blob.rows());
  EXPECT_GT(features->own_surface_offsets.cwiseAbs().maxCoeff(), 0.0f);
  const std::string with = SerializeFeatures(*features, options);
  EXPECT_EQ(with.size(), without.size() + 12 * static_cast<size_t>(blob.rows()));
  auto back = ParseFeatures(with, options);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->own_surface_offsets, features->own_surface_offsets);
  EXPECT_EQ(back->fpfh, features->fpfh);

  auto old = ParseFeatures(testing::FeaturesAsVersionOne(without), options);
  ASSERT_TRUE(old.ok()) << old.status().ToString();
  EXPECT_EQ(old->own_surface_offsets.rows(), 0);
  EXPECT_EQ(old->points, features->points);

  // The rule field sits right after the descriptors: another rule's offsets are dropped.
  std::string body = with.substr(0, with.size() - 32);
  const size_t rule_at = without.size() - 32 - 12;
  const uint32_t other_rule = kOwnSurfaceRule + 1;
  std::memcpy(&body[rule_at], &other_rule, 4);
  const Sha256Digest sum = Sha256(body);
  body.append(reinterpret_cast<const char*>(sum.data()), 32);
  auto other = ParseFeatures(body, options);
  ASSERT_TRUE(other.ok()) << other.status().ToString();
  EXPECT_EQ(other->own_surface_offsets.rows(), 0);
}

}  // namespace
}  // namespace pointmark
