#include "core/attacks/scene.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "core/attacks/attacks.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/point_spacing.h"
#include "tests/core/test_clouds.h"

namespace pointmark {
namespace {

// Colors encode the source row (i, 2i, 3i), so a test can tell where an
// output row came from; clutter rows are grey (equal channels).
PointCloud Tagged(Eigen::MatrixX3d positions) {
  PointCloud cloud;
  cloud.positions = std::move(positions);
  cloud.colors.resize(cloud.size(), 3);
  for (Eigen::Index i = 0; i < cloud.size(); ++i) cloud.colors.row(i) << i, 2.0 * i, 3.0 * i;
  return cloud;
}

bool Identical(const PointCloud& a, const PointCloud& b) {
  return a.positions.rows() == b.positions.rows() && a.positions == b.positions &&
         a.colors.rows() == b.colors.rows() && a.colors == b.colors;
}

void ExpectInvalid(const Result<PointCloud>& result, const std::vector<std::string>& words) {
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInvalidArgument);
  for (const std::string& word : words) {
    EXPECT_NE(result.status().message().find(word), std::string::npos)
        << "\"" << result.status().message() << "\" does not mention \"" << word << "\"";
  }
}

double Spacing(const Eigen::MatrixX3d& points) {
  auto tree = KdTree::Build(points);
  EXPECT_TRUE(tree.ok());
  return MedianSpacing(*tree);
}

// ---- Clutter -------------------------------------------------------------------

TEST(SceneAttacksTest, ClutterKeepsTheModelFirstAndAppendsExactlyRatioTimesN) {
  const PointCloud model = Tagged(testing::Blob(3000));
  for (double ratio : {0.5, 1.0, 2.0, 2.5, 4.0}) {
    SCOPED_TRACE(ratio);
    auto scene = AddClutter(model, {.ratio = ratio, .seed = 3});
    ASSERT_TRUE(scene.ok()) << scene.status().ToString();
    ASSERT_EQ(scene->size(), 3000 + std::llround(ratio * 3000));
    EXPECT_TRUE(scene->positions.topRows(3000) == model.positions);
    EXPECT_TRUE(scene->colors.topRows(3000) == model.colors);
    EXPECT_TRUE(scene->positions.allFinite());
    // Clutter is grey on the input's 0..255 scale.
    for (Eigen::Index i = 3000; i < scene->size(); ++i) {
      const Eigen::RowVector3d c = scene->colors.row(i);
      ASSERT_EQ(c.x(), c.y());
      ASSERT_EQ(c.y(), c.z());
      ASSERT_GE(c.x(), 96);
      ASSERT_LE(c.x(), 160);
    }
  }
  auto none = AddClutter(model, {.ratio = 0});
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(Identical(*none, model));
}

TEST(SceneAttacksTest, ClutterPrimitivesStayOutOfTheModelsBoundingBox) {
  const PointCloud model = Tagged(testing::Blob(2000));
  const BoundingBox model_box = ComputeBoundingBox(model.positions);
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    for (double ratio : {1.0, 2.0}) {
      SCOPED_TRACE(::testing::Message() << "seed " << seed << " ratio " << ratio);
      auto scene = AddClutter(model, {.ratio = ratio, .seed = seed});
      ASSERT_TRUE(scene.ok());
      // Each primitive has its own grey level: group rows by it.
      std::map<double, std::vector<Eigen::Index>> primitives;
      for (Eigen::Index i = model.size(); i < scene->size(); ++i) {
        primitives[scene->colors(i, 0)].push_back(i);
      }
      EXPECT_GE(primitives.size(), 2u);
      for (const auto& [grey, rows] : primitives) {
        Eigen::MatrixX3d points(rows.size(), 3);
        for (size_t r = 0; r < rows.size(); ++r) points.row(r) = scene->positions.row(rows[r]);
        const BoundingBox box = ComputeBoundingBox(points);
        const bool overlap = (box.min.array() <= model_box.max.array()).all() &&
                             (model_box.min.array() <= box.max.array()).all();
        EXPECT_FALSE(overlap) << "primitive with grey " << grey;
        // Sized like the model (0.3 to 1 diagonals for the primitive's
        // largest side; a rotated box's bounding box is larger).
        EXPECT_GT(box.MaxExtent(), 0.1 * model_box.Diagonal());
        EXPECT_LT(box.Diagonal(), 3.2 * model_box.Diagonal());
        // Beside it, not far away.
        const Eigen::Vector3d gap = (box.min - model_box.max).cwiseMax(model_box.min - box.max);
        EXPECT_LT(gap.maxCoeff(), 6 * model_box.Diagonal());
      }
    }
  }
}

TEST(SceneAttacksTest, ClutterDensityIsLikeTheModels) {
  // A 20000-point blob: sizes are not clamped, so the clutter's median
  // spacing should match the model's.
  const PointCloud model = Tagged(testing::Blob(20000));
  const double model_spacing = Spacing(model.positions);
  auto scene = AddClutter(model, {.ratio = 1, .seed = 5});
  ASSERT_TRUE(scene.ok());
  const double clutter_spacing = Spacing(scene->positions.bottomRows(20000));
  std::printf("model spacing %.4f, clutter spacing %.4f\n", model_spacing, clutter_spacing);
  EXPECT_GT(clutter_spacing, 0.6 * model_spacing);
  EXPECT_LT(clutter_spacing, 1.6 * model_spacing);
}

TEST(SceneAttacksTest, ClutterIsDeterministicBySeedAndKeepsColorlessClouds) {
  PointCloud model;
  model.positions = testing::Blob(1500);
  auto a = AddClutter(model, {.ratio = 1, .seed = 7});
  auto b = AddClutter(model, {.ratio = 1, .seed = 7});
  auto c = AddClutter(model, {.ratio = 1, .seed = 8});
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_TRUE(Identical(*a, *b));
  EXPECT_FALSE(Identical(*a, *c));
  EXPECT_EQ(a->colors.rows(), 0);
  // Colors on a 0..1 scale get grey on that scale.
  PointCloud unit = model;
  unit.colors = Eigen::MatrixX3d::Constant(1500, 3, 0.25);
  auto scene = AddClutter(unit, {.ratio = 1});
  ASSERT_TRUE(scene.ok());
  EXPECT_LE(scene->colors.maxCoeff(), 1.0);
  EXPECT_GT(scene->colors.bottomRows(1500).minCoeff(), 0.3);
}

TEST(SceneAttacksTest, ClutterRejectsBadOptions) {
  const PointCloud model = Tagged(testing::Blob(500));
  ExpectInvalid(AddClutter(model, {.ratio = 4.5}), {"ratio", "[0, 4]", "4.5"});
  ExpectInvalid(AddClutter(model, {.ratio = -1}), {"ratio"});
  ExpectInvalid(AddClutter(model, {.ratio = std::nan("")}), {"ratio"});
  PointCloud point;
  point.positions = Eigen::MatrixX3d::Ones(5, 3);
  ExpectInvalid(AddClutter(point, {}), {"5 points coincide"});
  ExpectInvalid(AddClutter(PointCloud{}, {}), {"no points"});
  ExpectInvalid(RunAttack(model, {"clutter", {{"ratio", "5"}}, 1}), {"clutter", "ratio"});
}

// ---- Single view -------------------------------------------------------------

// Share of `cloud`'s points a default single view keeps, over seeds 1..seeds.
std::vector<double> VisibleShares(const PointCloud& cloud, int seeds) {
  std::vector<double> shares;
  for (int seed = 1; seed <= seeds; ++seed) {
    auto view = ScanFromViewpoint(cloud, {.seed = static_cast<uint64_t>(seed)});
    EXPECT_TRUE(view.ok());
    shares.push_back(static_cast<double>(view->size()) / static_cast<double>(cloud.size()));
  }
  return shares;
}

TEST(SceneAttacksTest, SingleViewKeepsAboutHalfOfAClosedSurface) {
  for (const auto& [name, cloud] : {std::pair{"blob", Tagged(testing::Blob(20000))},
                                    std::pair{"sphere", Tagged(testing::FibonacciSphere(20000))}}) {
    const std::vector<double> shares = VisibleShares(cloud, 8);
    double lo = 1, hi = 0, mean = 0;
    for (double s : shares) {
      lo = std::min(lo, s);
      hi = std::max(hi, s);
      mean += s / static_cast<double>(shares.size());
    }
    std::printf("%s: kept share mean %.3f, min %.3f, max %.3f over 8 viewpoints\n", name, mean, lo,
                hi);
    ::testing::Test::RecordProperty(std::string(name) + "_kept_share_mean", std::to_string(mean));
    EXPECT_GE(mean, 0.35) << name;
    EXPECT_LE(mean, 0.55) << name;
    EXPECT_GE(lo, 0.3) << name;
    EXPECT_LE(hi, 0.6) << name;
  }
}

TEST(SceneAttacksTest, SingleViewKeepsTheFrontUnchangedAndInOrder) {
  const PointCloud sphere = Tagged(testing::FibonacciSphere(20000));
  const Eigen::Vector3d view = Eigen::Vector3d(1, 2, -0.5).normalized();
  auto scan = ScanFromViewpoint(sphere, {.random_direction = false, .direction = 3 * view});
  ASSERT_TRUE(scan.ok());
  std::vector<char> kept(sphere.size(), 0);
  int previous = -1;
  for (Eigen::Index r = 0; r < scan->size(); ++r) {
    const int source = static_cast<int>(scan->colors(r, 0));
    ASSERT_GT(source, previous);  // original order
    previous = source;
    ASSERT_TRUE(scan->positions.row(r) == sphere.positions.row(source));
    kept[source] = 1;
    // Nothing from behind the silhouette beyond the depth tolerance.
    EXPECT_GT(sphere.positions.row(source).dot(view), -0.15);
  }
  // Where the surface faces the camera, every point survives (density kept).
  for (Eigen::Index i = 0; i < sphere.size(); ++i) {
    if (sphere.positions.row(i).dot(view) > 0.8) {
      EXPECT_TRUE(kept[i]) << "row " << i;
    }
  }
}

TEST(SceneAttacksTest, SingleViewNoiseMovesAlongTheView) {
  const PointCloud blob = Tagged(testing::Blob(5000));
  const double diagonal = ComputeBoundingBox(blob.positions).Diagonal();
  SingleViewOptions options{.random_direction = false, .direction = Eigen::Vector3d::UnitY()};
  auto clean = ScanFromViewpoint(blob, options);
  options.noise_sigma = 0.002;
  auto noisy = ScanFromViewpoint(blob, options);
  ASSERT_TRUE(clean.ok() && noisy.ok());
  ASSERT_EQ(clean->size(), noisy->size());
  const Eigen::MatrixX3d moved = noisy->positions - clean->positions;
  EXPECT_EQ(moved.col(0).cwiseAbs().maxCoeff(), 0);
  EXPECT_EQ(moved.col(2).cwiseAbs().maxCoeff(), 0);
  const double rms = std::sqrt(moved.col(1).squaredNorm() / static_cast<double>(moved.rows()));
  EXPECT_NEAR(rms / diagonal, 0.002, 0.0003);
}

TEST(SceneAttacksTest, SingleViewIsDeterministicBySeed) {
  const PointCloud blob = Tagged(testing::Blob(3000));
  auto a = ScanFromViewpoint(blob, {.noise_sigma = 0.001, .seed = 4});
  auto b = ScanFromViewpoint(blob, {.noise_sigma = 0.001, .seed = 4});
  auto c = ScanFromViewpoint(blob, {.noise_sigma = 0.001, .seed = 5});
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_TRUE(Identical(*a, *b));
  EXPECT_FALSE(Identical(*a, *c));
  // Without colors in, none out.
  PointCloud bare;
  bare.positions = blob.positions;
  auto d = ScanFromViewpoint(bare, {});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->colors.rows(), 0);
}

TEST(SceneAttacksTest, SingleViewRejectsBadOptions) {
  const PointCloud blob = Tagged(testing::Blob(500));
  ExpectInvalid(ScanFromViewpoint(blob, {.cell_fraction = 0.5}),
                {"cell_fraction", "[0.001, 0.1]", "0.5"});
  ExpectInvalid(ScanFromViewpoint(blob, {.depth_tolerance = -1}), {"depth_tolerance"});
  ExpectInvalid(ScanFromViewpoint(blob, {.noise_sigma = 0.1}), {"noise_sigma", "0.05"});
  ExpectInvalid(
      ScanFromViewpoint(blob, {.random_direction = false, .direction = Eigen::Vector3d::Zero()}),
      {"direction", "non-zero"});
  ExpectInvalid(RunAttack(blob, {"single_view", {{"cell_fraction", "0"}}, 1}),
                {"single_view", "cell_fraction"});
  auto by_name =
      RunAttack(blob, {"single_view", {{"direction", "-z"}, {"noise_sigma", "0.001"}}, 1});
  ASSERT_TRUE(by_name.ok()) << by_name.status().ToString();
  EXPECT_LT(by_name->size(), blob.size());
}

}  // namespace
}  // namespace pointmark
