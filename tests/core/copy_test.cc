// One mark per copy (issue 12): copies of one cloud under one key must be as
// unrelated as copies under two keys, further copies may reuse the first's
// eigenvectors, one extraction serves every copy (Detect), and assets
// escrowed before version-2 records keep verifying.
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <random>

#include "core/io/cloud_io.h"
#include "core/modulation.h"
#include "core/record_io.h"
#include "core/watermark.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

using testing::InPlace;
using testing::SmallParams;
using testing::WavySheet;

CopyNonce NonceOf(uint64_t seed) {
  std::mt19937_64 rng(seed);
  CopyNonce nonce{};
  for (auto& byte : nonce) byte = static_cast<uint8_t>(rng());
  return nonce;
}

TEST(CopyTest, TwoEmbedsOfOneCloudAndKeyAreUnrelatedCopies) {
  const PointCloud cloud = WavySheet(4000, 21);
  auto alice = Embed(cloud, "owner key", SmallParams());
  auto bob = Embed(cloud, "owner key", SmallParams());
  ASSERT_TRUE(alice.ok() && bob.ok());
  ASSERT_TRUE(alice->record.copy_nonce && bob->record.copy_nonce);
  EXPECT_NE(*alice->record.copy_nonce, *bob->record.copy_nonce);
  EXPECT_NE(alice->marked.positions, bob->marked.positions);
  // The same patches: the layout depends on the cloud and parameters only.
  EXPECT_EQ(alice->record.patches, bob->record.patches);

  auto own = Verify(cloud, alice->record, "owner key", alice->marked, InPlace());
  auto other = Verify(cloud, alice->record, "owner key", bob->marked, InPlace());
  ASSERT_TRUE(own.ok() && other.ok());
  EXPECT_TRUE(own->present);
  EXPECT_LE(own->p_value, 1e-9);
  // Bob's copy carries the owner's key too, but not Alice's mark.
  EXPECT_FALSE(other->present);
  EXPECT_GT(other->p_value, 1e-3);
}

// Under the null, z = b1.b2 / sqrt(m) of two unrelated +-1 chip vectors is
// N(0, 1): the copies' chip vectors must look like a wrong key's.
TEST(CopyTest, ChipVectorsOfTwoCopiesCorrelateLikeAWrongKeys) {
  PcaFrame frame;
  frame.eigenvalues = Eigen::Vector3d(3, 2, 0.5);
  frame.axes = Eigen::Matrix3d::Identity();
  const int m = 400, w = 16, pairs = 300;
  const auto chips = [&](const std::string& key, const std::optional<CopyNonce>& nonce) {
    const Sha1Digest h = WatermarkHash(key, frame, nonce);
    return ChipValues(ChipSigns(h, PrngMode::kKeyed, 0, m), WatermarkBits(h, w));
  };
  const auto moments = [&](bool copies) {
    double sum = 0, sum2 = 0;
    for (int t = 0; t < pairs; ++t) {
      const Eigen::VectorXd a =
          copies ? chips("owner", NonceOf(2 * t)) : chips("owner", NonceOf(1));
      const Eigen::VectorXd b = copies ? chips("owner", NonceOf(2 * t + 1))
                                       : chips("wrong " + std::to_string(t), NonceOf(1));
      const double z = a.dot(b) / std::sqrt(static_cast<double>(m));
      sum += z;
      sum2 += z * z;
    }
    const double mean = sum / pairs;
    return std::pair<double, double>(mean, sum2 / pairs - mean * mean);
  };
  for (bool copies : {true, false}) {
    const auto [mean, variance] = moments(copies);
    // The mean of 300 N(0,1) has standard deviation 0.058.
    EXPECT_LT(std::abs(mean), 0.25) << (copies ? "copies" : "wrong keys");
    EXPECT_GT(variance, 0.75) << (copies ? "copies" : "wrong keys");
    EXPECT_LT(variance, 1.3) << (copies ? "copies" : "wrong keys");
  }
  // The same nonce gives the same chips: a copy is reproducible from its record.
  EXPECT_EQ(chips("owner", NonceOf(5)), chips("owner", NonceOf(5)));
}

// Tracing tests one suspect against many copies on one extraction: the other
// copies' nonces must be calibrated like wrong keys (share of p <= x near x),
// and Detect with the copy's own nonce must agree with Verify.
TEST(CopyTest, OtherCopiesOnOneExtractionAreCalibrated) {
  const PointCloud cloud = WavySheet(2000, 22);
  EmbedOptions options;
  options.copy_nonce = NonceOf(1000);
  auto marked = Embed(cloud, "owner", SmallParams(), options);
  ASSERT_TRUE(marked.ok());
  auto spectra = ExtractSpectra(cloud, marked->record, marked->marked, InPlace());
  ASSERT_TRUE(spectra.ok()) << spectra.status().ToString();
  const VerifyReport own = Detect(*spectra, marked->record.params, marked->record.frame, "owner",
                                  marked->record.copy_nonce, InPlace());
  auto verified = Verify(cloud, marked->record, "owner", marked->marked, InPlace());
  ASSERT_TRUE(verified.ok());
  EXPECT_TRUE(own.present);
  EXPECT_EQ(own.p_value, verified->p_value);
  EXPECT_EQ(own.c_hat, verified->c_hat);

  const int trials = 400;
  int below_10 = 0, below_50 = 0;
  for (int t = 0; t < trials; ++t) {
    const VerifyReport r = Detect(*spectra, marked->record.params, marked->record.frame, "owner",
                                  NonceOf(t), InPlace());
    EXPECT_FALSE(r.present) << "copy " << t;
    below_10 += r.p_value <= 0.10;
    below_50 += r.p_value <= 0.50;
  }
  // The same bounds as wrong keys (WatermarkTest.WrongKeyPValuesAreCalibrated):
  // the combined p-value is conservative (docs/method.md), so the shares sit
  // at or below x.
  EXPECT_LE(below_10, 0.10 * trials * 1.6);
  EXPECT_GE(below_10, 0.10 * trials * 0.3);
  EXPECT_LE(below_50, 0.50 * trials * 1.2);
  EXPECT_GE(below_50, 0.50 * trials * 0.6);
}

TEST(CopyTest, FurtherCopyWithTheFirstCopysBasesIsTheSameAsSolvingThem) {
  const PointCloud cloud = WavySheet(3000, 23);
  auto first = Embed(cloud, "owner", SmallParams());
  ASSERT_TRUE(first.ok());
  EmbedOptions solved;
  solved.copy_nonce = NonceOf(7);
  EmbedOptions reused = solved;
  int supplied = 0;
  reused.basis_source = [&](size_t k) -> Result<PatchBasis> {
    ++supplied;  // ParallelFor: threads = 1 below
    return first->record.bases.at(k);
  };
  reused.threads = 1;
  auto a = Embed(cloud, "owner", SmallParams(), solved);
  auto b = Embed(cloud, "owner", SmallParams(), reused);
  ASSERT_TRUE(a.ok() && b.ok()) << b.status().ToString();
  EXPECT_EQ(supplied, static_cast<int>(first->record.patches.size()));
  EXPECT_EQ(a->marked.positions, b->marked.positions);
  EXPECT_EQ(a->record.marked_digest, b->record.marked_digest);

  // A basis that does not fit its patch is damage, not a silent mismark.
  EmbedOptions wrong = reused;
  wrong.basis_source = [&](size_t k) -> Result<PatchBasis> {
    PatchBasis b = first->record.bases.at(k);
    b.vectors.conservativeResize(b.vectors.rows() - 1, Eigen::NoChange);
    return b;
  };
  auto c = Embed(cloud, "owner", SmallParams(), wrong);
  EXPECT_EQ(c.status().code(), StatusCode::kDataLoss) << c.status().ToString();
}

// A further copy repeats its source's layout as given, not as this build's
// patching would make it (an escrow made by an earlier build keeps its own),
// and a layout that is not one of the cloud is refused, naming the patch.
TEST(CopyTest, FurtherCopyUsesTheGivenLayout) {
  const PointCloud cloud = WavySheet(3000, 25);
  WatermarkParams other = SmallParams();
  other.patch_size = 2 * other.min_patch_points();
  auto coarse = Embed(cloud, "owner", other);
  ASSERT_TRUE(coarse.ok()) << coarse.status().ToString();
  EmbedOptions given;
  given.layout = &coarse->record.patches;
  auto copy = Embed(cloud, "owner", SmallParams(), given);
  ASSERT_TRUE(copy.ok()) << copy.status().ToString();
  EXPECT_EQ(copy->record.patches, coarse->record.patches);
  auto own = Embed(cloud, "owner", SmallParams());
  ASSERT_TRUE(own.ok());
  EXPECT_NE(own->record.patches, coarse->record.patches);

  std::vector<std::vector<int32_t>> twice = coarse->record.patches;
  twice[1].insert(twice[1].begin(), twice[0].back());
  std::sort(twice[1].begin(), twice[1].end());
  given.layout = &twice;
  auto refused = Embed(cloud, "owner", SmallParams(), given);
  EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("patch 1 names point"), std::string::npos)
      << refused.status().ToString();
}

// Pooled decoding sums each bit's counters over all tested patches: after
// re-embeddings by others at equal strength, single patches lose bits
// (C < 1) while the pooled counters still decode every bit.
TEST(CopyTest, PooledDecodingRecoversBitsThatSinglePatchesLose) {
  const PointCloud cloud = WavySheet(6000, 24);
  WatermarkParams p = SmallParams();
  EmbedOptions options;
  options.copy_nonce = NonceOf(1);
  auto marked = Embed(cloud, "owner", p, options);
  ASSERT_TRUE(marked.ok());
  PointCloud attacked = marked->marked;
  for (int i = 0; i < 6; ++i) {
    auto again = Embed(attacked, "pirate " + std::to_string(i), p, options);
    ASSERT_TRUE(again.ok());
    attacked = std::move(again->marked);
  }
  auto v = Verify(cloud, marked->record, "owner", attacked, InPlace());
  ASSERT_TRUE(v.ok());
  double mean_c = 0;
  for (const PatchReport& patch : v->patches) mean_c += patch.correlation;
  mean_c /= static_cast<double>(v->patches.size());
  // Every patch has lost bits, even the best; the pooled counters hold more
  // than the best patch does, and nearly all of them.
  EXPECT_LT(v->c_hat, 1.0);
  EXPECT_GT(v->c_pooled, v->c_hat) << "mean patch " << mean_c;
  EXPECT_GE(v->c_pooled, 0.9);

  // Wrong keys decode pooled bits at chance.
  double pooled = 0;
  const int keys = 60;
  for (int t = 0; t < keys; ++t) {
    auto wrong =
        Verify(cloud, marked->record, "wrong " + std::to_string(t), marked->marked, InPlace());
    ASSERT_TRUE(wrong.ok());
    pooled += wrong->c_pooled;
  }
  EXPECT_NEAR(pooled / keys, 0.5, 0.1);
}

// The fixture was written by `pointmark-lab embed --bits 8` of the build
// before version-2 records (commit f15d5ed): its record has no nonce, and
// the asset must verify with the mark it was given.
TEST(CopyTest, RegressionVersionOneAssetsKeepVerifying) {
  const std::string dir = std::string(POINTMARK_FIXTURES) + "/legacy-v1/";
  auto original = ReadCloudFile(dir + "original.ply");
  auto marked = ReadCloudFile(dir + "marked.ply");
  auto key = ReadFileToString(dir + "key");
  auto bytes = ReadFileToString(dir + "record.pmrec");
  ASSERT_TRUE(original.ok() && marked.ok() && key.ok() && bytes.ok());
  ASSERT_EQ((*bytes)[8], 1);  // format version 1
  auto record = ParseRecord(*bytes);
  ASSERT_TRUE(record.ok()) << record.status().ToString();
  EXPECT_FALSE(record->copy_nonce.has_value());
  auto again = SerializeRecord(*record, /*with_bases=*/true);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *bytes);
  auto v = Verify(original->cloud(), *record, *key, marked->cloud(), InPlace());
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->present);
  EXPECT_EQ(v->c_hat, 1.0);
  // A version-2 reading of the same copy (any nonce) does not find it.
  EmbedRecord with_nonce = *record;
  with_nonce.copy_nonce = NonceOf(3);
  auto w = Verify(original->cloud(), with_nonce, *key, marked->cloud(), InPlace());
  ASSERT_TRUE(w.ok());
  EXPECT_FALSE(w->present);
}

}  // namespace
}  // namespace pointmark
