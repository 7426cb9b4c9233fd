#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/geometry/point_cloud.h"
#include "core/identify/asset_index.h"
#include "core/identify/asset_signature.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

constexpr int kAssets = 30;

// Asset k: a bumpy blob of its own shape and size (4000-7000 points).
Eigen::MatrixX3d AssetCloud(int k) {
  return testing::BumpyBlob(4000 + 100 * k, 100 + static_cast<unsigned>(k));
}

// The rows of `p` on the positive side of a random plane through the
// centroid: about half of them.
Eigen::MatrixX3d CropHalf(const Eigen::MatrixX3d& p, std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d dir = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  const Eigen::RowVector3d c = p.colwise().mean();
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    if ((p.row(i) - c).dot(dir.transpose()) > 0) rows.push_back(i);
  }
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = p.row(rows[i]);
  return out;
}

AssetIndexOptions TestOptions() {
  AssetIndexOptions o;
  // A budget no run reaches, even under the sanitizers: results must not
  // depend on the machine's speed.
  o.time_budget_seconds = 300;
  return o;
}

class IdentifyTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    signatures_ = new std::vector<AssetSignature>();
    for (int k = 0; k < kAssets; ++k) {
      Result<AssetSignature> s = ComputeAssetSignature(AssetCloud(k));
      ASSERT_TRUE(s.ok()) << s.status().ToString();
      signatures_->push_back(std::move(s).value());
    }
  }
  static void TearDownTestSuite() {
    delete signatures_;
    signatures_ = nullptr;
  }

  static AssetIndex FullIndex(const AssetIndexOptions& options = TestOptions()) {
    AssetIndex index = std::move(AssetIndex::Create(options)).value();
    for (int k = 0; k < kAssets; ++k) {
      EXPECT_TRUE(index.Add(1000 + k, (*signatures_)[static_cast<size_t>(k)]).ok());
    }
    return index;
  }

  static std::vector<AssetSignature>* signatures_;
};

std::vector<AssetSignature>* IdentifyTest::signatures_ = nullptr;

TEST_F(IdentifyTest, SignatureIsBoundedAndDeterministic) {
  const AssetSignature& s = (*signatures_)[0];
  EXPECT_GT(s.descriptors.rows(), 100);
  EXPECT_LE(s.descriptors.rows(), SignatureOptions().max_descriptors);
  EXPECT_EQ(s.positions.rows(), s.descriptors.rows());
  EXPECT_NEAR(s.voxel, s.spacing * LevelRatio(s.level), 1e-12 * s.voxel);
  const std::string a = std::move(SerializeSignature(s)).value();
  const std::string b =
      std::move(SerializeSignature(std::move(ComputeAssetSignature(AssetCloud(0))).value()))
          .value();
  EXPECT_EQ(a, b);
  EXPECT_LE(a.size(), 104u + 144u * 1000u);
}

TEST_F(IdentifyTest, SignatureRoundTrip) {
  const AssetSignature& s = (*signatures_)[3];
  const Result<std::string> bytes = SerializeSignature(s);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  const Result<AssetSignature> back = ParseSignature(*bytes);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->level, s.level);
  EXPECT_EQ(back->normal_neighbors, s.normal_neighbors);
  EXPECT_EQ(back->feature_radius_voxels, s.feature_radius_voxels);
  EXPECT_EQ(back->spacing, s.spacing);
  EXPECT_EQ(back->voxel, s.voxel);
  EXPECT_EQ(back->diagonal, s.diagonal);
  EXPECT_EQ(back->point_count, s.point_count);
  EXPECT_EQ(back->downsampled_points, s.downsampled_points);
  EXPECT_EQ(back->centroid, s.centroid);
  EXPECT_EQ(back->positions, s.positions);
  EXPECT_EQ(back->descriptors, s.descriptors);
}

TEST_F(IdentifyTest, CorruptSignaturesAreRejectedWithTheReason) {
  const std::string good = std::move(SerializeSignature((*signatures_)[1])).value();
  // A flipped byte anywhere after the version: the checksum (or the length
  // field, which says so) catches it.
  for (size_t at : {size_t{20}, size_t{60}, good.size() / 2, good.size() - 1}) {
    std::string bad = good;
    bad[at] = static_cast<char>(bad[at] ^ 0x40);
    const Result<AssetSignature> r = ParseSignature(bad);
    ASSERT_FALSE(r.ok()) << "flipped byte " << at;
    EXPECT_EQ(r.status().code(), StatusCode::kDataLoss) << r.status().ToString();
  }
  {
    std::string bad = good;
    bad[0] = 'X';
    const Result<AssetSignature> r = ParseSignature(bad);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("magic"), std::string::npos);
  }
  {
    std::string bad = good;
    const uint32_t version = 7;
    std::memcpy(bad.data() + 8, &version, sizeof version);
    const Result<AssetSignature> r = ParseSignature(bad);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("version 7"), std::string::npos) << r.status().message();
  }
  // Every truncation fails cleanly, naming truncation or shortness.
  for (size_t n = 0; n < good.size(); n += 997) {
    const Result<AssetSignature> r = ParseSignature(std::string_view(good).substr(0, n));
    ASSERT_FALSE(r.ok()) << n;
    EXPECT_EQ(r.status().code(), StatusCode::kDataLoss) << r.status().ToString();
  }
  const Result<AssetSignature> cut = ParseSignature(good.substr(0, good.size() - 10));
  EXPECT_NE(cut.status().message().find("truncated"), std::string::npos) << cut.status().message();
  const Result<AssetSignature> longer = ParseSignature(good + "xyz");
  EXPECT_EQ(longer.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(longer.status().message().find("trailing"), std::string::npos);
}

TEST(AssetSignatureTest, DegenerateAssetsAreRejected) {
  Eigen::MatrixX3d line(500, 3);
  for (int i = 0; i < 500; ++i) line.row(i) << i * 0.01, 2 * i * 0.01, 0;
  const Result<AssetSignature> r = ComputeAssetSignature(line);
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("collinear"), std::string::npos) << r.status().message();
  Eigen::MatrixX3d bad = testing::Blob(500);
  bad(7, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(ComputeAssetSignature(bad).status().code(), StatusCode::kInvalidArgument);
  SignatureOptions o;
  o.max_descriptors = 0;
  EXPECT_EQ(ComputeAssetSignature(testing::Blob(500), o).status().code(),
            StatusCode::kInvalidArgument);
}

TEST_F(IdentifyTest, HalfCropsInAnyPoseRankTheirSourceFirst) {
  const AssetIndex index = FullIndex();
  ASSERT_EQ(index.size(), static_cast<size_t>(kAssets));
  for (const int k : {2, 11, 19, 27}) {
    std::mt19937 rng(static_cast<unsigned>(k));
    const Eigen::MatrixX3d half = CropHalf(AssetCloud(k), rng);
    const AffineTransform pose = testing::RandomSimilarity(rng, 0.5, 2);
    const Eigen::MatrixX3d suspect = pose.Apply(half);
    RankStats stats;
    const Result<std::vector<IdentifyCandidate>> r = index.Rank(suspect, 5, {}, &stats);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ASSERT_FALSE(r->empty());
    EXPECT_EQ(r->front().asset_id, 1000 + k) << "asset " << k;
    EXPECT_TRUE(r->front().verified);
    EXPECT_GT(r->front().inliers, 10);
    EXPECT_LE(r->size(), 5u);
    EXPECT_FALSE(stats.budget_exhausted);
    EXPECT_GT(stats.levels_described, 0);
    // The reported pose undoes the suspect's: its points land within a third
    // of a signature voxel of where they came from (the blob's diagonal is
    // about 3.5, its voxel 3 % of that; measured 0.002-0.006).
    EXPECT_NEAR(r->front().scale * pose.Scale(), 1, 0.05) << "asset " << k;
    const Eigen::MatrixX3d back = r->front().transform.Apply(suspect);
    EXPECT_LT(std::sqrt((back - half).rowwise().squaredNorm().mean()), 0.03) << "asset " << k;
    EXPECT_GT(r->front().fit_points, 0);
  }
}

TEST_F(IdentifyTest, ClutteredSuspectRanksItsSourceInTheTopThree) {
  const AssetIndex index = FullIndex();
  for (const int k : {5, 23}) {
    std::mt19937 rng(static_cast<unsigned>(100 + k));
    const Eigen::MatrixX3d object = AssetCloud(k);
    // As many points of a shape that is not indexed, beside the object.
    Eigen::MatrixX3d clutter = testing::BumpyBlob(static_cast<int>(object.rows()), 9000);
    clutter.rowwise() += Eigen::RowVector3d(6, 1, 0);
    Eigen::MatrixX3d both(object.rows() + clutter.rows(), 3);
    both << object, clutter;
    const Eigen::MatrixX3d suspect = testing::RandomSimilarity(rng, 0.5, 2).Apply(both);
    const Result<std::vector<IdentifyCandidate>> r = index.Rank(suspect, 3);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    const bool found = std::any_of(
        r->begin(), r->end(), [&](const IdentifyCandidate& c) { return c.asset_id == 1000 + k; });
    EXPECT_TRUE(found) << "asset " << k;
  }
}

TEST_F(IdentifyTest, RankIsDeterministicAcrossThreadsAndCallers) {
  AssetIndexOptions one = TestOptions();
  one.threads = 1;
  const AssetIndex serial = FullIndex(one);
  const AssetIndex parallel = FullIndex();
  std::mt19937 rng(77);
  const Eigen::MatrixX3d suspect =
      testing::RandomSimilarity(rng, 0.5, 2).Apply(CropHalf(AssetCloud(8), rng));
  const auto key = [](const std::vector<IdentifyCandidate>& v) {
    std::vector<std::pair<int64_t, int>> out;
    for (const IdentifyCandidate& c : v) out.push_back({c.asset_id, c.inliers});
    return out;
  };
  const auto expected = key(*serial.Rank(suspect, 5));
  EXPECT_EQ(key(*parallel.Rank(suspect, 5)), expected);
  // Concurrent callers of one index.
  std::vector<std::vector<std::pair<int64_t, int>>> got(3);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < got.size(); ++t) {
    threads.emplace_back([&, t] { got[t] = key(*parallel.Rank(suspect, 5)); });
  }
  for (auto& t : threads) t.join();
  for (const auto& g : got) EXPECT_EQ(g, expected);
}

TEST_F(IdentifyTest, RemoveTakesAnAssetOut) {
  AssetIndex index = FullIndex();
  std::mt19937 rng(4);
  const Eigen::MatrixX3d suspect =
      testing::RandomSimilarity(rng, 0.5, 2).Apply(CropHalf(AssetCloud(14), rng));
  ASSERT_EQ(index.Rank(suspect, 1)->front().asset_id, 1014);
  ASSERT_TRUE(index.Remove(1014).ok());
  EXPECT_EQ(index.size(), static_cast<size_t>(kAssets - 1));
  const Result<std::vector<IdentifyCandidate>> r = index.Rank(suspect, 10);
  ASSERT_TRUE(r.ok());
  for (const IdentifyCandidate& c : *r) EXPECT_NE(c.asset_id, 1014);
  EXPECT_EQ(index.Remove(1014).code(), StatusCode::kNotFound);
  // Removing most assets compacts the pool; the rest still rank.
  for (int k = 0; k < kAssets; ++k) {
    if (k == 14 || k == 20) continue;
    ASSERT_TRUE(index.Remove(1000 + k).ok());
  }
  ASSERT_TRUE(index.Add(1014, (*signatures_)[14]).ok());
  EXPECT_EQ(index.size(), 2u);
  EXPECT_EQ(index.Rank(suspect, 1)->front().asset_id, 1014);
}

TEST_F(IdentifyTest, AddChecksIdsAndSignatures) {
  AssetIndex index = std::move(AssetIndex::Create(TestOptions())).value();
  ASSERT_TRUE(index.Add(1, (*signatures_)[0]).ok());
  EXPECT_EQ(index.Add(1, (*signatures_)[1]).code(), StatusCode::kAlreadyExists);
  AssetSignature other = (*signatures_)[1];
  other.feature_radius_voxels = 7;
  const Status s = index.Add(2, other);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("radius"), std::string::npos) << s.message();
  AssetSignature broken = (*signatures_)[1];
  broken.positions.resize(3, 3);
  EXPECT_EQ(index.Add(3, broken).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(index.size(), 1u);
  AssetIndexOptions bad = TestOptions();
  bad.neighbors = 1;
  EXPECT_EQ(AssetIndex::Create(bad).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(IdentifyTest, EmptyIndexGivesNoCandidates) {
  const AssetIndex index = std::move(AssetIndex::Create(TestOptions())).value();
  const Result<std::vector<IdentifyCandidate>> r = index.Rank(AssetCloud(0), 5);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->empty());
}

TEST_F(IdentifyTest, DegenerateSuspectsGetAClearError) {
  AssetIndex index = std::move(AssetIndex::Create(TestOptions())).value();
  ASSERT_TRUE(index.Add(1, (*signatures_)[0]).ok());
  Eigen::MatrixX3d line(2000, 3);
  for (int i = 0; i < 2000; ++i) line.row(i) << 1 + i * 0.001, 2 - i * 0.002, 3 + i * 0.003;
  const Result<std::vector<IdentifyCandidate>> r = index.Rank(line, 5);
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("collinear"), std::string::npos) << r.status().message();
  Eigen::MatrixX3d plane(2000, 3);
  for (int i = 0; i < 2000; ++i) plane.row(i) << i % 40, i / 40, 0;
  EXPECT_NE(index.Rank(plane, 5).status().message().find("coplanar"), std::string::npos);
  EXPECT_EQ(index.Rank(Eigen::MatrixX3d(2, 3), 5).status().code(), StatusCode::kFailedPrecondition);
  Eigen::MatrixX3d nan = AssetCloud(0);
  nan(3, 2) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(index.Rank(nan, 5).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(index.Rank(AssetCloud(0), 0).status().code(), StatusCode::kInvalidArgument);
  // Too few points at every level: a precondition naming the count.
  const Result<std::vector<IdentifyCandidate>> tiny = index.Rank(testing::Blob(20), 5);
  EXPECT_EQ(tiny.status().code(), StatusCode::kFailedPrecondition) << tiny.status().ToString();
}

}  // namespace
}  // namespace pointmark
