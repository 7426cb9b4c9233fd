#include "core/extract/global_registration.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "core/extract/fpfh.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/normals.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_io.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Checks `estimate` (suspect -> original) against `truth` (original ->
// suspect): their composition must be the identity within 2 degrees, 1 % in
// scale and 1 % of the diagonal at the original's centroid.
void ExpectRecovers(const GlobalRegistrationResult& r, const AffineTransform& truth,
                    const Eigen::MatrixX3d& original, const std::string& label) {
  const AffineTransform c = r.suspect_to_original.Compose(truth);
  const double scale = c.Scale();
  const Eigen::Matrix3d rotation = c.linear / scale;
  const double angle = Eigen::AngleAxisd(Eigen::Quaterniond(rotation).normalized()).angle();
  const Eigen::Vector3d centroid = original.colwise().mean().transpose();
  const double diagonal = ComputeBoundingBox(original).Diagonal();
  EXPECT_LT(angle * 180 / kPi, 2) << label;
  EXPECT_NEAR(scale, 1, 0.01) << label;
  EXPECT_LT((c.Apply(centroid) - centroid).norm(), 0.01 * diagonal) << label;
}

// L1 distance between two descriptors, as a share of their total mass (300).
double DescriptorDistance(const FpfhMatrix& a, Eigen::Index i, const FpfhMatrix& b,
                          Eigen::Index j) {
  return (a.row(i) - b.row(j)).cwiseAbs().sum() / 300.0;
}

class GlobalRegistrationTest : public ::testing::Test {
 protected:
  GlobalRegistrationTest()
      : original_(testing::Blob(8000)), diagonal_(ComputeBoundingBox(original_).Diagonal()) {
    // A budget no run reaches, even under the sanitizers: results must not
    // depend on the machine's speed.
    options_.time_budget_seconds = 120;
  }

  GlobalRegistrationResult Run(const Eigen::MatrixX3d& suspect) {
    auto r = RegisterGlobally(original_, suspect, options_);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    if (!r.ok()) return {};
    EXPECT_FALSE(r->budget_exhausted);
    return *r;
  }

  Eigen::MatrixX3d original_;
  double diagonal_;
  GlobalRegistrationOptions options_;
};

TEST(FpfhTest, InvariantUnderSimilarityAndNormalSigns) {
  const Eigen::MatrixX3d points = testing::Blob(4000);
  std::mt19937 rng(5);
  const AffineTransform pose = testing::RandomSimilarity(rng, 0.5, 2);
  const double radius = 0.4;
  const KdTree a = std::move(KdTree::Build(points)).value();
  const KdTree b = std::move(KdTree::Build(pose.Apply(points))).value();
  const Eigen::MatrixX3d na = std::move(EstimateNormals(a, 16)).value();
  Eigen::MatrixX3d nb = std::move(EstimateNormals(b, 16)).value();
  // Normal signs are arbitrary: flip every third one.
  for (Eigen::Index i = 0; i < nb.rows(); i += 3) nb.row(i) *= -1;
  const FpfhMatrix fa = std::move(ComputeFpfh(a, na, radius)).value();
  const FpfhMatrix fb = std::move(ComputeFpfh(b, nb, radius * pose.Scale())).value();
  ASSERT_EQ(fa.rows(), points.rows());
  std::vector<double> same, other;
  for (Eigen::Index i = 0; i < fa.rows(); ++i) {
    same.push_back(DescriptorDistance(fa, i, fb, i));
    other.push_back(DescriptorDistance(fa, i, fb, (i * 7919 + 1234) % fa.rows()));
    // Every block sums to 100.
    for (int f = 0; f < 3; ++f) ASSERT_NEAR(fa.row(i).segment<11>(11 * f).sum(), 100, 1e-3);
  }
  std::sort(same.begin(), same.end());
  std::sort(other.begin(), other.end());
  // Equal up to rounding except where a feature sits on a bin edge (or a
  // neighbour on the radius).
  EXPECT_LT(same[same.size() / 2], 1e-6);
  EXPECT_LT(same[same.size() * 99 / 100], 0.02);
  EXPECT_GT(other[other.size() / 2], 0.1);  // and they are discriminative
  // Thread count does not change the result.
  const FpfhMatrix serial = std::move(ComputeFpfh(a, na, radius, 1)).value();
  EXPECT_EQ(serial, fa);
}

TEST(FpfhTest, HellingerMapGivesUnitBlocksAndTheHellingerDistance) {
  const Eigen::MatrixX3d points = testing::Blob(2000);
  const KdTree tree = std::move(KdTree::Build(points)).value();
  const Eigen::MatrixX3d normals = std::move(EstimateNormals(tree, 16)).value();
  const FpfhMatrix plain = std::move(ComputeFpfh(tree, normals, 0.4)).value();
  FpfhMatrix mapped = plain;
  MapToHellinger(mapped.data(), static_cast<size_t>(mapped.rows()));
  for (Eigen::Index i = 0; i < plain.rows(); i += 97) {
    const Eigen::Index j = (i * 7919 + 1234) % plain.rows();
    double expected = 0;
    for (int f = 0; f < 3; ++f) {
      // Each block becomes a unit vector (its shares sum to 1) ...
      ASSERT_NEAR(mapped.row(i).segment<11>(11 * f).squaredNorm(), 1, 1e-5) << i;
      // ... and the squared distance of two blocks is 2 - 2 BC, BC the
      // Bhattacharyya coefficient of the two histograms.
      double bc = 0;
      for (int b = 11 * f; b < 11 * (f + 1); ++b)
        bc += std::sqrt(double{plain(i, b)} / 100 * double{plain(j, b)} / 100);
      expected += 2 - 2 * bc;
    }
    EXPECT_NEAR((mapped.row(i) - mapped.row(j)).squaredNorm(), expected, 1e-5) << i;
  }
  float bad[kFpfhBins] = {-4.0f, 100.0f};
  MapToHellinger(bad, 1);
  EXPECT_EQ(bad[0], 0.0f);  // a negative entry counts as 0, not NaN
  EXPECT_EQ(bad[1], 1.0f);
}

TEST(FpfhTest, VoxelDownsampleTakesCentroidsInCellOrder) {
  Eigen::MatrixX3d p(5, 3);
  p << 0.1, 0.1, 0.1,  //
      1.5, 0.2, 0.2,   //
      0.3, 0.3, 0.3,   //
      0.2, 1.4, 0.1,   //
      1.9, 0.8, 0.4;
  auto d = VoxelDownsample(p, 1.0);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_EQ(d->rows(), 3);
  EXPECT_TRUE(d->row(0).isApprox(Eigen::RowVector3d(0.2, 0.2, 0.2)));
  EXPECT_TRUE(d->row(1).isApprox(Eigen::RowVector3d(0.2, 1.4, 0.1)));
  EXPECT_TRUE(d->row(2).isApprox(Eigen::RowVector3d(1.7, 0.5, 0.3)));
  EXPECT_EQ(VoxelDownsample(p, 0).status().code(), StatusCode::kInvalidArgument);
}

TEST_F(GlobalRegistrationTest, RecoversFullCopiesInRandomPoses) {
  for (unsigned seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
    const GlobalRegistrationResult r = Run(truth.Apply(original_));
    ExpectRecovers(r, truth, original_, "seed " + std::to_string(seed));
    EXPECT_GT(r.fitness, 0.9);
    EXPECT_LT(r.rms, 1e-3 * diagonal_);
  }
}

TEST_F(GlobalRegistrationTest, RecoversHalfCrop) {
  std::mt19937 rng(11);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d half = testing::CropAlong(original_, Eigen::Vector3d(1, 0.3, -0.2), 0.5);
  ExpectRecovers(Run(truth.Apply(half)), truth, original_, "50 % crop");
}

TEST_F(GlobalRegistrationTest, RecoversThirtyPercentCrop) {
  std::mt19937 rng(12);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d part = testing::CropAlong(original_, Eigen::Vector3d(-0.4, 1, 0.5), 0.7);
  ExpectRecovers(Run(truth.Apply(part)), truth, original_, "30 % crop");
}

TEST_F(GlobalRegistrationTest, RecoversCopyBesideClutter) {
  std::mt19937 rng(13);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::Index n = original_.rows();
  Eigen::MatrixX3d scene(2 * n, 3);
  scene.topRows(n) = original_;
  scene.bottomRows(n) = testing::Torus(static_cast<int>(n), Eigen::Vector3d(4.8, 0.5, 0), 3);
  const GlobalRegistrationResult r = Run(truth.Apply(scene));
  ExpectRecovers(r, truth, original_, "clutter");
}

TEST_F(GlobalRegistrationTest, RecoversNoisyCopy) {
  std::mt19937 rng(14);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  std::normal_distribution<double> noise(0, 0.005 * diagonal_ / std::sqrt(3.0));
  Eigen::MatrixX3d noisy = original_;
  for (Eigen::Index i = 0; i < noisy.size(); ++i) noisy.data()[i] += noise(rng);
  ExpectRecovers(Run(truth.Apply(noisy)), truth, original_, "0.5 % noise");
}

TEST_F(GlobalRegistrationTest, DeterministicAndPrecomputedFeaturesAgree) {
  std::mt19937 rng(15);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d suspect =
      truth.Apply(testing::CropAlong(original_, Eigen::Vector3d(0, 1, 1), 0.5));
  const GlobalRegistrationResult a = Run(suspect);
  const GlobalRegistrationResult b = Run(suspect);
  auto features = ComputeOriginalFeatures(original_, options_);
  ASSERT_TRUE(features.ok()) << features.status().ToString();
  auto c = RegisterGlobally(original_, *features, suspect, options_);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  for (const GlobalRegistrationResult* other :
       std::vector<const GlobalRegistrationResult*>{&b, &c.value()}) {
    EXPECT_EQ(a.suspect_to_original.linear, other->suspect_to_original.linear);
    EXPECT_EQ(a.suspect_to_original.translation, other->suspect_to_original.translation);
    EXPECT_EQ(a.iterations, other->iterations);
    EXPECT_EQ(a.inliers, other->inliers);
  }
  ExpectRecovers(a, truth, original_, "determinism");
}

TEST_F(GlobalRegistrationTest, TinyBudgetIsReportedAndStillAnswers) {
  // 1 % noise: few correct matches, so RANSAC would need far more than the
  // guaranteed 2048 samples to reach its confidence.
  std::mt19937 rng(16);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  std::normal_distribution<double> noise(0, 0.01 * diagonal_ / std::sqrt(3.0));
  Eigen::MatrixX3d noisy = original_;
  for (Eigen::Index i = 0; i < noisy.size(); ++i) noisy.data()[i] += noise(rng);
  GlobalRegistrationOptions hurried = options_;
  hurried.time_budget_seconds = 1e-6;
  auto r = RegisterGlobally(original_, truth.Apply(noisy), hurried);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->budget_exhausted);
  EXPECT_EQ(r->scale_trials, 1);
  EXPECT_EQ(r->iterations, 2048);  // the guaranteed minimum, then the budget
}

TEST_F(GlobalRegistrationTest, RejectsDegenerateInput) {
  // Too few points after downsampling.
  Eigen::MatrixX3d twelve(12, 3);
  for (int i = 0; i < 12; ++i) twelve.row(i) = original_.row(i * 8000 / 12 + 300);
  auto few = RegisterGlobally(original_, twelve, options_);
  ASSERT_FALSE(few.ok());
  EXPECT_EQ(few.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(few.status().message().find("suspect has 12 points after downsampling"),
            std::string::npos)
      << few.status().message();
  EXPECT_NE(few.status().message().find("needs 30"), std::string::npos);
  // A plane and a line.
  Eigen::MatrixX3d plane = testing::HeightFieldPatch(2000, 1);
  plane.col(2).setZero();
  auto flat = RegisterGlobally(original_, plane, options_);
  ASSERT_FALSE(flat.ok());
  EXPECT_EQ(flat.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(flat.status().message().find("suspect is coplanar"), std::string::npos)
      << flat.status().message();
  Eigen::MatrixX3d line = Eigen::MatrixX3d::Zero(500, 3);
  line.col(0) = Eigen::VectorXd::LinSpaced(500, 0, 1);
  auto straight = RegisterGlobally(line, original_, options_);
  ASSERT_FALSE(straight.ok());
  EXPECT_EQ(straight.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(straight.status().message().find("original is collinear"), std::string::npos)
      << straight.status().message();
  // Non-finite coordinates and bad options.
  Eigen::MatrixX3d bad = original_;
  bad(7, 2) = std::nan("");
  auto nan = RegisterGlobally(original_, bad, options_);
  EXPECT_EQ(nan.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(nan.status().message().find("suspect point 7"), std::string::npos)
      << nan.status().message();
  GlobalRegistrationOptions wrong;
  wrong.min_scale = 3;
  EXPECT_EQ(RegisterGlobally(original_, original_, wrong).status().code(),
            StatusCode::kInvalidArgument);
}

Eigen::MatrixX3d ReadBunny() {
  auto file = ReadCloudFile(std::string(POINTMARK_FIXTURES) + "/bunny.ply");
  EXPECT_TRUE(file.ok()) << file.status().ToString();
  return file.ok() ? file->cloud().positions : Eigen::MatrixX3d();
}

TEST(GlobalRegistrationBunnyTest, RecoversHalfOfTheBunnyInASimilarityPose) {
  const Eigen::MatrixX3d bunny = ReadBunny();
  ASSERT_EQ(bunny.rows(), 34835);
  std::mt19937 rng(21);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d half = testing::CropAlong(bunny, Eigen::Vector3d(0.3, -1, 0.4), 0.5);
  GlobalRegistrationOptions options;
  options.time_budget_seconds = 120;  // as in GlobalRegistrationTest
  auto r = RegisterGlobally(bunny, truth.Apply(half), options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ExpectRecovers(*r, truth, bunny, "bunny half");
}

}  // namespace
}  // namespace pointmark
