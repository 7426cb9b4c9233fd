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

// n random points on a torus (major radius 1.5, minor 0.5) centred at
// `center`, uniform in area: clutter of a different shape.
Eigen::MatrixX3d Torus(int n, const Eigen::Vector3d& center, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 2 * kPi), accept(0, 1);
  constexpr double kMajor = 1.5, kMinor = 0.5;
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n;) {
    const double a = u(rng), b = u(rng);
    // Area element is proportional to (R + r cos b): rejection sampling.
    if (accept(rng) * (kMajor + kMinor) > kMajor + kMinor * std::cos(b)) continue;
    const double ring = kMajor + kMinor * std::cos(b);
    p.row(i++) =
        (center + Eigen::Vector3d(ring * std::cos(a), kMinor * std::sin(b), ring * std::sin(a)))
            .transpose();
  }
  return p;
}

// Rows of `points` whose projection on `direction` is above the `drop`
// quantile: a half-space crop keeping 1 - drop of the points.
Eigen::MatrixX3d Crop(const Eigen::MatrixX3d& points, const Eigen::Vector3d& direction,
                      double drop) {
  const Eigen::VectorXd h = points * direction.normalized();
  std::vector<double> sorted(h.data(), h.data() + h.size());
  std::sort(sorted.begin(), sorted.end());
  const double cut = sorted[static_cast<size_t>(drop * static_cast<double>(sorted.size()))];
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < h.size(); ++i) {
    if (h(i) >= cut) rows.push_back(i);
  }
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(rows.size()), 3);
  for (size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = points.row(rows[i]);
  return out;
}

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
  const Eigen::MatrixX3d half = Crop(original_, Eigen::Vector3d(1, 0.3, -0.2), 0.5);
  ExpectRecovers(Run(truth.Apply(half)), truth, original_, "50 % crop");
}

TEST_F(GlobalRegistrationTest, RecoversThirtyPercentCrop) {
  std::mt19937 rng(12);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::MatrixX3d part = Crop(original_, Eigen::Vector3d(-0.4, 1, 0.5), 0.7);
  ExpectRecovers(Run(truth.Apply(part)), truth, original_, "30 % crop");
}

TEST_F(GlobalRegistrationTest, RecoversCopyBesideClutter) {
  std::mt19937 rng(13);
  const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
  const Eigen::Index n = original_.rows();
  Eigen::MatrixX3d scene(2 * n, 3);
  scene.topRows(n) = original_;
  scene.bottomRows(n) = Torus(static_cast<int>(n), Eigen::Vector3d(4.8, 0.5, 0), 3);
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
  const Eigen::MatrixX3d suspect = truth.Apply(Crop(original_, Eigen::Vector3d(0, 1, 1), 0.5));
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
  const Eigen::MatrixX3d half = Crop(bunny, Eigen::Vector3d(0.3, -1, 0.4), 0.5);
  GlobalRegistrationOptions options;
  options.time_budget_seconds = 120;  // as in GlobalRegistrationTest
  auto r = RegisterGlobally(bunny, truth.Apply(half), options);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ExpectRecovers(*r, truth, bunny, "bunny half");
}

// Timing, not a check: run with --gtest_also_run_disabled_tests
// --gtest_filter='*Timing*'. Prints the wall time of RegisterGlobally with the
// original's features precomputed; POINTMARK_TIMING_CLOUD names an extra cloud.
TEST(GlobalRegistrationTimingTest, DISABLED_PrintsWallTimes) {
  std::vector<std::pair<std::string, Eigen::MatrixX3d>> clouds = {{"bunny", ReadBunny()}};
  if (const char* extra = std::getenv("POINTMARK_TIMING_CLOUD")) {
    auto file = ReadCloudFile(extra);
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    clouds.emplace_back(extra, file->cloud().positions);
  }
  for (const auto& [name, cloud] : clouds) {
    const GlobalRegistrationOptions options;
    auto t0 = std::chrono::steady_clock::now();
    auto features = ComputeOriginalFeatures(cloud, options);
    ASSERT_TRUE(features.ok()) << features.status().ToString();
    const double precompute =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (unsigned seed : {1u, 2u, 3u}) {
      std::mt19937 rng(seed);
      const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
      for (const double drop : {0.0, 0.5}) {
        const Eigen::MatrixX3d suspect =
            truth.Apply(drop > 0 ? Crop(cloud, Eigen::Vector3d(1, 0.2, 0.1), drop) : cloud);
        t0 = std::chrono::steady_clock::now();
        auto r = RegisterGlobally(cloud, *features, suspect, options);
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        ASSERT_TRUE(r.ok()) << r.status().ToString();
        std::printf(
            "%s (%ld pts, features %.3f s) seed %u crop %.0f%%: %ld pts, %.3f s, %d/%d "
            "inliers, %d iterations, fitness %.3f%s\n",
            name.c_str(), static_cast<long>(cloud.rows()), precompute, seed, drop * 100,
            static_cast<long>(suspect.rows()), seconds, r->inliers, r->correspondences,
            r->iterations, r->fitness, r->budget_exhausted ? " BUDGET" : "");
        ExpectRecovers(*r, truth, cloud, name);
      }
    }
  }
}

// Robustness sweep, not a check: 10 random similarity poses per attack on the
// Blob (or the bunny with POINTMARK_SWEEP_BUNNY=1), printing the share within
// the tolerances of ExpectRecovers and the slowest call. Run with
// --gtest_also_run_disabled_tests --gtest_filter='*Sweep*'.
TEST(GlobalRegistrationSweepTest, DISABLED_PrintsSuccessRates) {
  const char* which = std::getenv("POINTMARK_SWEEP_BUNNY");
  Eigen::MatrixX3d cloud = which ? ReadBunny() : testing::Blob(8000);
  const double diagonal = ComputeBoundingBox(cloud).Diagonal();
  const char* cases[] = {"full",   "crop50", "crop25", "clutter", "clutter2x", "noise0.5",
                         "thin50", "thin25", "noise1", "view",    "viewscan"};
  for (const char* name : cases) {
    int ok = 0, total = 0;
    double worst_time = 0;
    for (unsigned seed = 1; seed <= 10; ++seed) {
      std::mt19937 rng(seed * 101);
      const AffineTransform truth = testing::RandomSimilarity(rng, 0.5, 2);
      std::normal_distribution<double> normal(0, 1);
      const Eigen::Vector3d dir(normal(rng), normal(rng), normal(rng));
      Eigen::MatrixX3d s = cloud;
      const std::string c = name;
      if (c == "crop50") s = Crop(cloud, dir, 0.5);
      if (c == "crop25") s = Crop(cloud, dir, 0.75);
      if (c == "view" || c == "viewscan") {
        // z-buffer from a random direction: one front-most point per cell.
        const Eigen::Vector3d z = dir.normalized();
        const Eigen::Vector3d x = z.unitOrthogonal(), y = z.cross(x);
        const double cell = 0.01 * diagonal;
        std::map<std::pair<long, long>, std::pair<double, Eigen::Index>> front;
        for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
          const Eigen::Vector3d p = cloud.row(i).transpose();
          const std::pair<long, long> key(std::lround(p.dot(x) / cell),
                                          std::lround(p.dot(y) / cell));
          auto [it, inserted] = front.try_emplace(key, p.dot(z), i);
          if (!inserted && p.dot(z) > it->second.first) it->second = {p.dot(z), i};
        }
        std::vector<Eigen::Index> rows;
        for (const auto& [key, value] : front) rows.push_back(value.second);
        std::sort(rows.begin(), rows.end());
        s.resize(static_cast<Eigen::Index>(rows.size()), 3);
        for (size_t i = 0; i < rows.size(); ++i)
          s.row(static_cast<Eigen::Index>(i)) = cloud.row(rows[i]);
        if (c == "viewscan") {
          std::normal_distribution<double> noise(0, 0.002 * diagonal / std::sqrt(3.0));
          for (Eigen::Index i = 0; i < s.size(); ++i) s.data()[i] += noise(rng);
        }
      }
      if (c == "clutter2x") {
        const BoundingBox box = ComputeBoundingBox(cloud);
        const double size = (box.max - box.min).maxCoeff();
        Eigen::MatrixX3d t =
            Torus(static_cast<int>(2 * cloud.rows()), Eigen::Vector3d::Zero(), seed);
        t *= size / 3.0;
        t.rowwise() += (box.max + Eigen::Vector3d(size * 0.8, 0, 0)).transpose();
        s.resize(3 * cloud.rows(), 3);
        s << cloud, t;
      }
      if (c == "clutter") {
        const BoundingBox box = ComputeBoundingBox(cloud);
        const double size = (box.max - box.min).maxCoeff();
        Eigen::MatrixX3d t = Torus(static_cast<int>(cloud.rows()), Eigen::Vector3d::Zero(), seed);
        t *= size / 4.0;
        t.rowwise() += (box.max + Eigen::Vector3d(size * 0.6, 0, 0)).transpose();
        s.resize(2 * cloud.rows(), 3);
        s << cloud, t;
      }
      if (c == "noise0.5" || c == "noise1") {
        std::normal_distribution<double> noise(
            0, (c == "noise1" ? 0.01 : 0.005) * diagonal / std::sqrt(3.0));
        for (Eigen::Index i = 0; i < s.size(); ++i) s.data()[i] += noise(rng);
      }
      if (c == "thin50" || c == "thin25") {
        std::vector<Eigen::Index> rows;
        std::bernoulli_distribution keep(c == "thin25" ? 0.25 : 0.5);
        for (Eigen::Index i = 0; i < cloud.rows(); ++i)
          if (keep(rng)) rows.push_back(i);
        s.resize(static_cast<Eigen::Index>(rows.size()), 3);
        for (size_t i = 0; i < rows.size(); ++i)
          s.row(static_cast<Eigen::Index>(i)) = cloud.row(rows[i]);
      }
      const auto t0 = std::chrono::steady_clock::now();
      auto r = RegisterGlobally(cloud, truth.Apply(s), {});
      worst_time = std::max(
          worst_time, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      ++total;
      if (!r.ok()) {
        std::printf("  %s seed %u: %s\n", name, seed, r.status().ToString().c_str());
        continue;
      }
      const AffineTransform m = r->suspect_to_original.Compose(truth);
      const double scale = m.Scale();
      const double angle =
          Eigen::AngleAxisd(Eigen::Quaterniond(Eigen::Matrix3d(m.linear / scale)).normalized())
              .angle() *
          180 / kPi;
      const Eigen::Vector3d centroid = cloud.colwise().mean().transpose();
      const double terr = (m.Apply(centroid) - centroid).norm() / diagonal;
      if (std::getenv("POINTMARK_SWEEP_VERBOSE"))
        std::printf("  %s seed %u: %ld pts, scale %.2f, angle %.2f inl %d/%d fit %.2f it %d\n",
                    name, seed, static_cast<long>(s.rows()), truth.Scale(), angle, r->inliers,
                    r->correspondences, r->fitness, r->iterations);
      const bool good = angle < 2 && std::abs(scale - 1) < 0.01 && terr < 0.01;
      ok += good;
      if (!good)
        std::printf("  %s seed %u: angle %.2f scale %.4f t %.4f inliers %d/%d fit %.2f it %d%s\n",
                    name, seed, angle, scale, terr, r->inliers, r->correspondences, r->fitness,
                    r->iterations, r->budget_exhausted ? " BUDGET" : "");
    }
    std::printf("%s: %d/%d worst %.3f s\n", name, ok, total, worst_time);
  }
}
}  // namespace
}  // namespace pointmark
