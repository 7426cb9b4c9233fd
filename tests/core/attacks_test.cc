#include "core/attacks/attacks.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <set>
#include <vector>

#include "core/geometry/kd_tree.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

// Colors encode the original row (i, 2i, 3i), so every test can tell which
// input point an output row came from.
void TagColors(PointCloud* cloud) {
  cloud->colors.resize(cloud->size(), 3);
  for (Eigen::Index i = 0; i < cloud->size(); ++i) cloud->colors.row(i) << i, 2.0 * i, 3.0 * i;
}

int SourceRow(const PointCloud& cloud, Eigen::Index row) {
  return static_cast<int>(cloud.colors(row, 0));
}

PointCloud RandomCloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PointCloud cloud;
  cloud.positions.resize(n, 3);
  for (int i = 0; i < n; ++i) cloud.positions.row(i) << 3.0 * u(rng), u(rng), 0.5 * u(rng);
  TagColors(&cloud);
  return cloud;
}

// Near-uniform sample of a sphere.
PointCloud Sphere(int n, double radius) {
  PointCloud cloud;
  cloud.positions = radius * testing::FibonacciSphere(n);
  TagColors(&cloud);
  return cloud;
}

// The sphere with radial noise of the given amplitude.
PointCloud NoisySphere(int n, double amplitude, unsigned seed) {
  PointCloud cloud = Sphere(n, 1.0);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  for (int i = 0; i < n; ++i) cloud.positions.row(i) *= 1.0 + u(rng);
  return cloud;
}

double MeanRadius(const PointCloud& cloud) {
  const Eigen::RowVector3d c = cloud.positions.colwise().mean();
  return (cloud.positions.rowwise() - c).rowwise().norm().mean();
}

// RMS deviation of the distance to the centroid from its mean.
double RadialNoise(const PointCloud& cloud) {
  const Eigen::RowVector3d c = cloud.positions.colwise().mean();
  const Eigen::VectorXd r = (cloud.positions.rowwise() - c).rowwise().norm();
  return std::sqrt((r.array() - r.mean()).square().mean());
}

bool Identical(const PointCloud& a, const PointCloud& b) {
  return a.positions.rows() == b.positions.rows() && a.positions == b.positions &&
         a.colors.rows() == b.colors.rows() && a.colors == b.colors;
}

AttackSpec Spec(const std::string& name, std::map<std::string, std::string> params = {},
                uint64_t seed = 1) {
  return AttackSpec{name, std::move(params), seed};
}

void ExpectInvalid(const Result<PointCloud>& result, const std::vector<std::string>& words) {
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  for (const std::string& word : words) {
    EXPECT_NE(result.status().message().find(word), std::string::npos)
        << "\"" << result.status().message() << "\" does not mention \"" << word << "\"";
  }
}

// ---- Determinism over the whole registry ------------------------------------

TEST(AttacksTest, EveryAttackIsDeterministicBySeed) {
  const PointCloud cloud = Sphere(1500, 2.0);
  const std::set<std::string> random = {"noise",   "remove",   "resample", "similarity", "affine",
                                        "reorder", "combined", "clutter",  "single_view"};
  for (const AttackInfo& info : ListAttacks()) {
    SCOPED_TRACE(info.name);
    auto a = RunAttack(cloud, Spec(info.name, {}, 7));
    auto b = RunAttack(cloud, Spec(info.name, {}, 7));
    auto c = RunAttack(cloud, Spec(info.name, {}, 8));
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ASSERT_TRUE(b.ok() && c.ok());
    EXPECT_GT(a->size(), 0);
    EXPECT_TRUE(a->has_colors());
    EXPECT_TRUE(Identical(*a, *b));
    // Seeds matter exactly where the attack draws random numbers.
    EXPECT_EQ(Identical(*a, *c), random.count(info.name) == 0);
  }
}

TEST(AttacksTest, ListAttacksDescribesEveryParameter) {
  std::set<std::string> names;
  for (const AttackInfo& info : ListAttacks()) {
    EXPECT_TRUE(names.insert(info.name).second) << "duplicate " << info.name;
    EXPECT_FALSE(info.description.empty());
    for (const AttackParam& param : info.params) {
      EXPECT_FALSE(param.default_value.empty()) << info.name << "." << param.name;
      EXPECT_FALSE(param.description.empty()) << info.name << "." << param.name;
      // The advertised default is accepted as an explicit value.
      auto r = RunAttack(Sphere(600, 1.0), Spec(info.name, {{param.name, param.default_value}}));
      EXPECT_TRUE(r.ok()) << info.name << "." << param.name << ": " << r.status().ToString();
    }
  }
  for (const char* expected :
       {"noise", "remove", "resample", "crop_plane", "crop_box", "similarity", "affine",
        "laplacian", "taubin", "quantize", "reorder", "combined", "clutter", "single_view"}) {
    EXPECT_EQ(names.count(expected), 1u) << expected;
  }
}

// ---- Noise ------------------------------------------------------------------

TEST(AttacksTest, NoiseIsBoundedWithUniformRms) {
  const PointCloud cloud = RandomCloud(20000, 3);
  const double intensity = 0.01;
  auto noisy = AddUniformNoise(cloud, {.intensity = intensity, .seed = 5});
  ASSERT_TRUE(noisy.ok());
  const double bound = intensity * ComputeBoundingBox(cloud.positions).MaxExtent();
  const Eigen::MatrixX3d d = noisy->positions - cloud.positions;
  EXPECT_LE(d.cwiseAbs().maxCoeff(), bound);
  // U(-A, A) has RMS A / sqrt(3); 60000 samples estimate it to about 0.2 %.
  const double rms = std::sqrt(d.array().square().mean());
  EXPECT_NEAR(rms, bound / std::sqrt(3.0), 0.02 * bound / std::sqrt(3.0));
  EXPECT_NEAR(d.mean(), 0.0, 0.01 * bound);
  EXPECT_GT(d.cwiseAbs().maxCoeff(), 0.99 * bound);  // the range is used
  EXPECT_EQ(noisy->colors, cloud.colors);
}

TEST(AttacksTest, NoiseRejectsBadIntensity) {
  const PointCloud cloud = RandomCloud(10, 1);
  ExpectInvalid(AddUniformNoise(cloud, {.intensity = -0.1}), {"intensity", "[0, 1]"});
  ExpectInvalid(RunAttack(cloud, Spec("noise", {{"intensity", "2"}})), {"intensity", "noise"});
  ExpectInvalid(RunAttack(cloud, Spec("noise", {{"intensity", "0.0x"}})), {"intensity", "0.0x"});
  ExpectInvalid(RunAttack(cloud, Spec("noise", {{"intensity", "nan"}})), {"intensity"});
}

// ---- Removal ------------------------------------------------------------------

TEST(AttacksTest, RemovalKeepsExactCountOrderAndColors) {
  const PointCloud cloud = RandomCloud(1001, 4);
  for (double percent : {0.0, 10.0, 33.3, 50.0, 90.0, 99.9}) {
    SCOPED_TRACE(percent);
    auto kept = RemoveRandomPoints(cloud, {.percent = percent, .seed = 11});
    ASSERT_TRUE(kept.ok());
    const auto expected = 1001 - std::llround(percent * 1001 / 100);
    ASSERT_EQ(kept->size(), expected);
    int previous = -1;
    int low_half = 0;
    for (Eigen::Index r = 0; r < kept->size(); ++r) {
      const int source = SourceRow(*kept, r);
      EXPECT_GT(source, previous);  // original order, no repeats
      previous = source;
      EXPECT_EQ(kept->positions.row(r), cloud.positions.row(source));
      low_half += source < 500;
    }
    // A random subset, not a prefix or suffix.
    if (percent > 0 && expected > 50) {
      EXPECT_NEAR(static_cast<double>(low_half) / expected, 0.5, 0.1);
    }
  }
}

TEST(AttacksTest, RemovalNeverEmptiesTheCloud) {
  ExpectInvalid(RemoveRandomPoints(RandomCloud(100, 1), {.percent = 100}), {"percent", "100"});
  // 60 % of one point rounds to one point: all of it.
  ExpectInvalid(RemoveRandomPoints(RandomCloud(1, 1), {.percent = 60}), {"percent", "remain"});
  ExpectInvalid(RunAttack(RandomCloud(10, 1), Spec("remove", {{"percent", "-1"}})), {"percent"});
}

// ---- Cropping -------------------------------------------------------------------

TEST(AttacksTest, HalfSpaceCropRemovesTheShareBeyondAPlane) {
  const PointCloud cloud = RandomCloud(5000, 6);
  const Eigen::Vector3d direction(1.0, 2.0, -1.0);
  auto cropped = CropHalfSpace(cloud, {.direction = direction, .percent = 20});
  ASSERT_TRUE(cropped.ok());
  ASSERT_EQ(cropped->size(), 4000);
  // Brute force: the kept points are exactly the 4000 lowest along n.
  const Eigen::Vector3d n = direction.normalized();
  const Eigen::RowVector3d centroid = cloud.positions.colwise().mean();
  const Eigen::VectorXd t = (cloud.positions.rowwise() - centroid) * n;
  std::vector<double> sorted(t.data(), t.data() + t.size());
  std::sort(sorted.begin(), sorted.end());
  std::set<int> kept;
  for (Eigen::Index r = 0; r < cropped->size(); ++r) {
    const int source = SourceRow(*cropped, r);
    kept.insert(source);
    EXPECT_EQ(cropped->positions.row(r), cloud.positions.row(source));
    EXPECT_LE(t[source], sorted[3999]);
  }
  EXPECT_EQ(kept.size(), 4000u);
}

TEST(AttacksTest, HalfSpaceCropByNamedAxis) {
  const PointCloud cloud = RandomCloud(2000, 7);
  auto cropped = RunAttack(cloud, Spec("crop_plane", {{"direction", "-y"}, {"percent", "50"}}));
  ASSERT_TRUE(cropped.ok());
  ASSERT_EQ(cropped->size(), 1000);
  std::vector<double> y(cloud.positions.col(1).data(), cloud.positions.col(1).data() + 2000);
  std::sort(y.begin(), y.end());
  // Cutting along -y removes the lowest y.
  EXPECT_GE(cropped->positions.col(1).minCoeff(), y[1000]);
  ExpectInvalid(RunAttack(cloud, Spec("crop_plane", {{"direction", "0,0,0"}})), {"direction"});
  ExpectInvalid(RunAttack(cloud, Spec("crop_plane", {{"direction", "1,2"}})), {"direction", "3"});
  ExpectInvalid(RunAttack(cloud, Spec("crop_plane", {{"percent", "100"}})), {"percent"});
}

TEST(AttacksTest, BoxCropKeepsExactlyThePointsInside) {
  const PointCloud cloud = RandomCloud(4000, 8);
  const Eigen::Vector3d lo(0.1, 0.2, 0.3), hi(0.6, 0.9, 1.0);
  auto cropped = CropBox(cloud, {.min_fraction = lo, .max_fraction = hi});
  ASSERT_TRUE(cropped.ok());
  const BoundingBox box = ComputeBoundingBox(cloud.positions);
  const Eigen::Array3d extent = (box.max - box.min).array();
  int inside = 0;
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    const Eigen::Array3d f = (cloud.positions.row(i).transpose() - box.min).array() / extent;
    inside += (f >= lo.array()).all() && (f <= hi.array()).all();
  }
  EXPECT_EQ(cropped->size(), inside);
  EXPECT_GT(inside, 0);
  for (Eigen::Index r = 0; r < cropped->size(); ++r) {
    const Eigen::Array3d f = (cropped->positions.row(r).transpose() - box.min).array() / extent;
    EXPECT_TRUE((f >= lo.array() - 1e-12).all() && (f <= hi.array() + 1e-12).all());
    EXPECT_EQ(cropped->positions.row(r), cloud.positions.row(SourceRow(*cropped, r)));
  }
  // The whole box keeps everything, extremes included.
  auto all = CropBox(
      cloud, {.min_fraction = Eigen::Vector3d::Zero(), .max_fraction = Eigen::Vector3d::Ones()});
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), cloud.size());
}

TEST(AttacksTest, BoxCropRejectsBadOrEmptyBoxes) {
  PointCloud corners;
  corners.positions.resize(2, 3);
  corners.positions << 0, 0, 0, 1, 1, 1;
  ExpectInvalid(CropBox(corners, {.min_fraction = Eigen::Vector3d::Constant(0.4),
                                  .max_fraction = Eigen::Vector3d::Constant(0.6)}),
                {"none"});
  ExpectInvalid(RunAttack(corners, Spec("crop_box", {{"min_fraction", "0.5,0,0"},
                                                     {"max_fraction", "0.4,1,1"}})),
                {"min_fraction", "x"});
  ExpectInvalid(RunAttack(corners, Spec("crop_box", {{"max_fraction", "1,1,1.5"}})),
                {"max_fraction", "z"});
}

// ---- Similarity and affine ------------------------------------------------------

TEST(AttacksTest, SimilarityScalesAllDistancesEqually) {
  const PointCloud cloud = RandomCloud(500, 9);
  for (const auto& params : std::vector<std::map<std::string, std::string>>{
           {{"scale", "2.5"}, {"translation", "10,-3,1"}},
           {{"angle", "73"}, {"axis", "1,1,0"}, {"scale", "0.4"}}}) {
    auto moved = RunAttack(cloud, Spec("similarity", params, 3));
    ASSERT_TRUE(moved.ok());
    const double scale = std::stod(params.at("scale"));
    std::mt19937 rng(1);
    for (int pair = 0; pair < 300; ++pair) {
      const int i = rng() % 500, j = rng() % 500;
      const double before = (cloud.positions.row(i) - cloud.positions.row(j)).norm();
      const double after = (moved->positions.row(i) - moved->positions.row(j)).norm();
      EXPECT_NEAR(after, scale * before, 1e-12 * (1 + after));
    }
  }
  // A random rotation moves the points.
  auto rotated = ApplySimilarity(cloud, {.seed = 4});
  ASSERT_TRUE(rotated.ok());
  EXPECT_GT((rotated->positions - cloud.positions).norm(), 0.1);
}

TEST(AttacksTest, SimilarityQuarterTurnAboutZ) {
  PointCloud cloud;
  cloud.positions.resize(2, 3);
  cloud.positions << 1, 0, 0, 0, 2, 5;
  auto turned = ApplySimilarity(cloud, {.random_rotation = false,
                                        .axis = Eigen::Vector3d(0, 0, 3),
                                        .angle_degrees = 90,
                                        .scale = 2,
                                        .translation = Eigen::Vector3d(1, 1, 1)});
  ASSERT_TRUE(turned.ok());
  EXPECT_TRUE(turned->positions.row(0).isApprox(Eigen::RowVector3d(1, 3, 1), 1e-12));
  EXPECT_TRUE(turned->positions.row(1).isApprox(Eigen::RowVector3d(-3, 1, 11), 1e-12));
  ExpectInvalid(ApplySimilarity(cloud, {.scale = 0}), {"scale"});
}

TEST(AttacksTest, AffineMatchesItsMatrix) {
  const PointCloud cloud = RandomCloud(300, 10);
  Eigen::Matrix3d a;
  a << 1, 2, 0, 0, 1, 0, 0.5, 0, 1;
  const Eigen::Vector3d t(1, 2, 3);
  auto mapped = RunAttack(
      cloud, Spec("affine", {{"matrix", "1,2,0,0,1,0,0.5,0,1"}, {"translation", "1,2,3"}}));
  ASSERT_TRUE(mapped.ok());
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d expected = a * cloud.positions.row(i).transpose() + t;
    EXPECT_TRUE(mapped->positions.row(i).transpose().isApprox(expected, 1e-14));
  }
  EXPECT_EQ(mapped->colors, cloud.colors);
  a << 1, 2, 3, 2, 4, 6, 0, 0, 1;  // rank 2
  ExpectInvalid(ApplyAffine(cloud, {.linear = a}), {"invertible"});
  ExpectInvalid(RunAttack(cloud, Spec("affine", {{"matrix", "1,0,0,0,1,0,0,0"}})), {"matrix", "9"});
  ExpectInvalid(
      RunAttack(cloud, Spec("affine", {{"matrix", "1,0,0,0,1,0,0,0,1"}, {"magnitude", "0.1"}})),
      {"magnitude"});
}

TEST(AttacksTest, RandomAffineIsWellConditionedNearIdentity) {
  for (uint64_t seed = 1; seed <= 50; ++seed) {
    auto affine = RandomAffine(seed, 0.25);
    ASSERT_TRUE(affine.ok());
    EXPECT_LE((affine->linear - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 0.25);
    const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d>(affine->linear).singularValues();
    EXPECT_LE(sv[0] / sv[2], 7.0);
    EXPECT_EQ(affine->translation, Eigen::Vector3d::Zero());
  }
  EXPECT_FALSE((RandomAffine(1, 0.1)->linear - Eigen::Matrix3d::Identity()).isZero());
  EXPECT_NE(RandomAffine(1, 0.1)->linear, RandomAffine(2, 0.1)->linear);
  ASSERT_FALSE(RandomAffine(1, 0.3).ok());
  EXPECT_NE(RandomAffine(1, 0.3).status().message().find("magnitude"), std::string::npos);
}

// ---- Smoothing --------------------------------------------------------------------

TEST(AttacksTest, TaubinShrinksLessThanLaplacian) {
  const PointCloud sphere = NoisySphere(3000, 0.02, 12);
  auto laplacian = SmoothLaplacian(sphere, {.iterations = 10});
  auto taubin = SmoothTaubin(sphere, {.iterations = 10});
  ASSERT_TRUE(laplacian.ok() && taubin.ok());
  const double r0 = MeanRadius(sphere);
  const double shrink_laplacian = r0 - MeanRadius(*laplacian);
  const double shrink_taubin = std::abs(r0 - MeanRadius(*taubin));
  EXPECT_GT(shrink_laplacian, 0);
  EXPECT_LT(shrink_taubin, 0.5 * shrink_laplacian);
  // Both remove most of the radial noise.
  EXPECT_LT(RadialNoise(*laplacian), 0.5 * RadialNoise(sphere));
  EXPECT_LT(RadialNoise(*taubin), 0.5 * RadialNoise(sphere));
  EXPECT_EQ(taubin->colors, sphere.colors);
}

TEST(AttacksTest, SmoothingReducesNoiseOfAPlane) {
  PointCloud plane;
  plane.positions.resize(60 * 60, 3);
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  for (int i = 0; i < 60; ++i) {
    for (int j = 0; j < 60; ++j) plane.positions.row(i * 60 + j) << i, j, u(rng);
  }
  const auto z_rms = [](const PointCloud& c) {
    const Eigen::VectorXd z = c.positions.col(2);
    return std::sqrt((z.array() - z.mean()).square().mean());
  };
  auto laplacian = RunAttack(plane, Spec("laplacian", {{"iterations", "5"}}));
  auto taubin = RunAttack(plane, Spec("taubin", {{"iterations", "5"}}));
  ASSERT_TRUE(laplacian.ok() && taubin.ok());
  EXPECT_LT(z_rms(*laplacian), 0.4 * z_rms(plane));
  EXPECT_LT(z_rms(*taubin), 0.5 * z_rms(plane));
  // Zero iterations leave the cloud alone.
  auto none = SmoothLaplacian(plane, {.iterations = 0});
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->positions, plane.positions);
}

TEST(AttacksTest, SmoothingRejectsBadParameters) {
  const PointCloud cloud = Sphere(100, 1);
  ExpectInvalid(RunAttack(cloud, Spec("taubin", {{"mu", "-0.4"}})), {"mu", "taubin"});
  ExpectInvalid(RunAttack(cloud, Spec("laplacian", {{"lambda", "1.5"}})), {"lambda"});
  ExpectInvalid(RunAttack(cloud, Spec("laplacian", {{"iterations", "-1"}})), {"iterations"});
  ExpectInvalid(RunAttack(cloud, Spec("laplacian", {{"iterations", "2.5"}})),
                {"iterations", "integer"});
  ExpectInvalid(RunAttack(cloud, Spec("taubin", {{"neighbors", "65"}})), {"neighbors"});
  ExpectInvalid(SmoothLaplacian(Sphere(5, 1), {}), {"5 points", "neighbors"});
}

TEST(AttacksTest, SmoothingHonoursCancellation) {
  Progress progress;
  progress.cancelled = [] { return true; };
  auto r = SmoothTaubin(Sphere(200, 1), {}, progress);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kCancelled);
}

// ---- Quantization and reordering --------------------------------------------------

TEST(AttacksTest, QuantizationErrorIsAtMostHalfAStep) {
  const PointCloud cloud = RandomCloud(3000, 14);
  const BoundingBox box = ComputeBoundingBox(cloud.positions);
  for (int bits : {1, 4, 8, 16, 32}) {
    SCOPED_TRACE(bits);
    auto q = QuantizeCoordinates(cloud, {.bits = bits});
    ASSERT_TRUE(q.ok());
    for (int a = 0; a < 3; ++a) {
      const double step = (box.max[a] - box.min[a]) / (std::ldexp(1.0, bits) - 1.0);
      const Eigen::VectorXd error = (q->positions.col(a) - cloud.positions.col(a)).cwiseAbs();
      EXPECT_LE(error.maxCoeff(), 0.5 * step * (1 + 1e-9));
      // Every value sits on the grid.
      const Eigen::ArrayXd level = (q->positions.col(a).array() - box.min[a]) / step;
      EXPECT_LE((level - level.round()).abs().maxCoeff(), 1e-6);
      if (bits <= 8) {
        std::set<double> distinct(q->positions.col(a).data(), q->positions.col(a).data() + 3000);
        EXPECT_LE(distinct.size(), size_t{1} << bits);
      }
    }
  }
  ExpectInvalid(RunAttack(cloud, Spec("quantize", {{"bits", "0"}})), {"bits", "[1, 32]"});
  ExpectInvalid(RunAttack(cloud, Spec("quantize", {{"bits", "33"}})), {"bits", "[1, 32]"});
}

TEST(AttacksTest, ReorderIsAPermutationWithColorsFollowing) {
  const PointCloud cloud = RandomCloud(1000, 15);
  auto shuffled = ShufflePoints(cloud, {.seed = 3});
  ASSERT_TRUE(shuffled.ok());
  ASSERT_EQ(shuffled->size(), 1000);
  std::vector<int> seen(1000, 0);
  int fixed = 0;
  for (Eigen::Index r = 0; r < 1000; ++r) {
    const int source = SourceRow(*shuffled, r);
    ASSERT_GE(source, 0);
    ASSERT_LT(source, 1000);
    ++seen[source];
    EXPECT_EQ(shuffled->positions.row(r), cloud.positions.row(source));
    fixed += source == r;
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), 1000);
  EXPECT_LT(fixed, 10);  // a random permutation has about one fixed point
}

// ---- Resampling ----------------------------------------------------------------------

TEST(AttacksTest, ResamplingStaysOnTheSurfaceAwayFromOriginals) {
  const int n = 1500;
  const PointCloud sphere = Sphere(n, 1.0);
  const double spacing = std::sqrt(4 * std::numbers::pi / n);
  auto resampled = ResampleSurface(sphere, {.seed = 21});
  ASSERT_TRUE(resampled.ok()) << resampled.status().ToString();
  ASSERT_EQ(resampled->size(), n);
  auto tree = KdTree::Build(sphere.positions);
  ASSERT_TRUE(tree.ok());
  double max_off_surface = 0, min_to_original = 1e9, mean_to_original = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    const Eigen::Vector3d p = resampled->positions.row(r).transpose();
    max_off_surface = std::max(max_off_surface, std::abs(p.norm() - 1.0));
    const double d = std::sqrt(tree->Nearest(p).distance2);
    min_to_original = std::min(min_to_original, d);
    mean_to_original += d / n;
    // The color is that of the original point it grew from, near it.
    const int source = SourceRow(*resampled, r);
    EXPECT_LT((p - sphere.positions.row(source).transpose()).norm(), 1.5 * spacing);
  }
  // Unprojected tangent offsets of 0.3-0.7 spacings would leave the sphere by
  // up to (0.7 * spacing)^2 / 2 = 1.3e-3; the MLS projection removes that.
  EXPECT_LT(max_off_surface, 2e-4);
  EXPECT_GT(min_to_original, 0.05 * spacing);
  EXPECT_GT(mean_to_original, 0.2 * spacing);
}

TEST(AttacksTest, LocalResamplingReplacesABall) {
  const int n = 2000;
  const PointCloud sphere = Sphere(n, 1.0);
  auto resampled = ResampleSurface(sphere, {.fraction = 0.2, .seed = 5});
  ASSERT_TRUE(resampled.ok());
  ASSERT_EQ(resampled->size(), n);
  std::vector<int> changed;
  for (int i = 0; i < n; ++i) {
    if (resampled->positions.row(i) != sphere.positions.row(i)) {
      changed.push_back(i);
    } else {
      EXPECT_EQ(resampled->colors.row(i), sphere.colors.row(i));
    }
  }
  ASSERT_EQ(changed.size(), 400u);
  // Brute force: some original point has exactly these 400 as its nearest.
  bool found_center = false;
  for (int c = 0; c < n && !found_center; ++c) {
    std::vector<std::pair<double, int>> d(n);
    for (int i = 0; i < n; ++i)
      d[i] = {(sphere.positions.row(i) - sphere.positions.row(c)).squaredNorm(), i};
    std::nth_element(d.begin(), d.begin() + 400, d.end());
    std::vector<int> ball;
    for (int i = 0; i < 400; ++i) ball.push_back(d[i].second);
    std::sort(ball.begin(), ball.end());
    found_center = ball == changed;
  }
  EXPECT_TRUE(found_center);
}

TEST(AttacksTest, ResamplingRejectsBadParameters) {
  const PointCloud sphere = Sphere(200, 1.0);
  ExpectInvalid(RunAttack(sphere, Spec("resample", {{"fraction", "0"}})), {"fraction"});
  ExpectInvalid(RunAttack(sphere, Spec("resample", {{"min_offset", "0.8"}})),
                {"min_offset", "max_offset"});
  ExpectInvalid(RunAttack(sphere, Spec("resample", {{"neighbors", "2"}})), {"neighbors"});
  ExpectInvalid(ResampleSurface(Sphere(8, 1.0), {}), {"8 points", "neighbors"});
}

// ---- Combined -------------------------------------------------------------------------

TEST(AttacksTest, CombinedAttackComposesTheSteps) {
  const PointCloud cloud = RandomCloud(4000, 16);
  auto attacked = CombinedAttack(cloud, {.seed = 9});
  ASSERT_TRUE(attacked.ok());
  const auto after_removal = 4000 - std::llround(0.25 * 4000);
  EXPECT_EQ(attacked->size(), after_removal - std::llround(0.15 * after_removal));
  // Survivors keep their order and colors through all four steps.
  for (Eigen::Index r = 1; r < attacked->size(); ++r) {
    EXPECT_LT(SourceRow(*attacked, r - 1), SourceRow(*attacked, r));
  }
  // With only the affine step left, the result is an affine image of the input.
  auto affine_only = CombinedAttack(
      cloud,
      {.removal_percent = 0, .crop_percent = 0, .noise_intensity = 0, .affine_magnitude = 0.2});
  ASSERT_TRUE(affine_only.ok());
  ASSERT_EQ(affine_only->size(), cloud.size());
  Eigen::MatrixXd design(cloud.size(), 4);
  design << cloud.positions, Eigen::VectorXd::Ones(cloud.size());
  const Eigen::MatrixXd fit = design.colPivHouseholderQr().solve(affine_only->positions);
  EXPECT_LT((design * fit - affine_only->positions).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_GT((fit.topRows(3) - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-3);

  ExpectInvalid(RunAttack(cloud, Spec("combined", {{"removal_percent", "100"}})),
                {"removal_percent"});
  ExpectInvalid(RunAttack(cloud, Spec("combined", {{"affine_magnitude", "0.5"}})),
                {"affine_magnitude"});
}

// ---- Registry errors and input checks ---------------------------------------------------

TEST(AttacksTest, RunAttackNamesWhatIsWrong) {
  const PointCloud cloud = RandomCloud(50, 17);
  ExpectInvalid(RunAttack(cloud, Spec("blur")), {"blur", "noise"});
  ExpectInvalid(RunAttack(cloud, Spec("noise", {{"intensty", "0.1"}})), {"intensty", "intensity"});
  ExpectInvalid(RunAttack(cloud, Spec("reorder", {{"percent", "1"}})), {"percent", "none"});
  ExpectInvalid(RunAttack(cloud, Spec("remove", {{"percent", ""}})), {"percent"});
  ExpectInvalid(RunAttack(cloud, Spec("similarity", {{"angle", "ninety"}})), {"angle", "ninety"});
}

TEST(AttacksTest, RejectsMalformedClouds) {
  ExpectInvalid(RunAttack(PointCloud{}, Spec("noise")), {"no points"});
  PointCloud mismatched = RandomCloud(10, 1);
  mismatched.colors.conservativeResize(4, 3);
  ExpectInvalid(RunAttack(mismatched, Spec("reorder")), {"10 points", "4 colors"});
  PointCloud nan = RandomCloud(10, 1);
  nan.positions(3, 2) = std::nan("");
  ExpectInvalid(RunAttack(nan, Spec("quantize")), {"point 3"});
  // A cloud without colors stays without colors.
  PointCloud bare = RandomCloud(100, 2);
  bare.colors.resize(0, 3);
  for (const AttackInfo& info : ListAttacks()) {
    auto r = RunAttack(bare, Spec(info.name));
    ASSERT_TRUE(r.ok()) << info.name << ": " << r.status().ToString();
    EXPECT_EQ(r->colors.rows(), 0) << info.name;
  }
}

}  // namespace
}  // namespace pointmark
