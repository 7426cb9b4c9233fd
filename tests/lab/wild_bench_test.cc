#include "lab/wild_bench.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

#include "core/geometry/kd_tree.h"
#include "tests/core/test_clouds.h"

namespace pointmark::lab {
namespace {

AffineTransform Inverse(const AffineTransform& t) {
  const Eigen::Matrix3d inverse = t.linear.inverse();
  return {inverse, -inverse * t.translation};
}

TEST(WildBenchTest, PerfectRegistrationHasNoError) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const AffineTransform pose = testing::RandomSimilarity(rng);
    const RegistrationError e =
        MeasureRegistrationError(Inverse(pose), pose, Eigen::Vector3d(1, -2, 0.5), 6.0);
    EXPECT_NEAR(e.rotation_degrees, 0, 1e-5);
    EXPECT_NEAR(e.scale_error, 0, 1e-12);
    EXPECT_NEAR(e.linear_error, 0, 1e-12);
    EXPECT_NEAR(e.translation_error, 0, 1e-12);
  }
}

TEST(WildBenchTest, ErrorsMeasureWhatIsLeftOver) {
  std::mt19937 rng(4);
  const AffineTransform pose = testing::RandomSimilarity(rng);
  const Eigen::Vector3d at(0.5, 0.25, -1);
  // A registration off by 10 degrees about z, 5 % in scale and 0.3 units at `at`.
  const Eigen::Matrix3d turn =
      1.05 * Eigen::AngleAxisd(10 * std::numbers::pi / 180, Eigen::Vector3d::UnitZ()).matrix();
  const AffineTransform off{turn, at - turn * at + Eigen::Vector3d(0, 0.3, 0)};
  const RegistrationError e = MeasureRegistrationError(off.Compose(Inverse(pose)), pose, at, 3.0);
  EXPECT_NEAR(e.rotation_degrees, 10, 1e-6);
  EXPECT_NEAR(e.scale_error, 0.05, 1e-9);
  EXPECT_NEAR(e.translation_error, 0.1, 1e-9);
  // |1.05 e^{i 10 deg} - 1| on the rotated plane.
  EXPECT_NEAR(e.linear_error, std::abs(1.05 * std::polar(1.0, 10 * std::numbers::pi / 180) - 1.0),
              1e-9);
  // A mirror image is as wrong as a rotation gets.
  const AffineTransform mirror{Eigen::Vector3d(1, 1, -1).asDiagonal(), Eigen::Vector3d::Zero()};
  EXPECT_EQ(MeasureRegistrationError(mirror, AffineTransform{}, at, 1).rotation_degrees, 180);
  EXPECT_NEAR(MeasureRegistrationError(mirror, AffineTransform{}, at, 1).linear_error, 2, 1e-12);
}

// Every suspect row that comes from the marked cloud is the known map of a
// marked point: the ground truth the error columns rest on.
TEST(WildBenchTest, SuspectsAreDeterministicAndTheirMapIsKnown) {
  PointCloud marked;
  marked.positions = testing::Blob(3000);
  marked.positions.rowwise() += Eigen::RowVector3d(10, -4, 2);  // off the origin
  auto tree = KdTree::Build(marked.positions);
  ASSERT_TRUE(tree.ok());
  const double diagonal = ComputeBoundingBox(marked.positions).Diagonal();
  ASSERT_EQ(WildAttackClasses().size(), 9u);
  for (const std::string& name : WildAttackClasses()) {
    SCOPED_TRACE(name);
    auto a = MakeWildSuspect(marked, name, 2);
    auto b = MakeWildSuspect(marked, name, 2);
    auto c = MakeWildSuspect(marked, name, 3);
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    ASSERT_TRUE(b.ok() && c.ok());
    EXPECT_TRUE(a->cloud.positions == b->cloud.positions);
    if (name != "quantized-8bit-in-place") {
      EXPECT_FALSE(a->cloud.positions.rows() == c->cloud.positions.rows() &&
                   a->cloud.positions == c->cloud.positions);
    }
    // Clutter rows come after the model's; combined adds noise, quantization rounds.
    const Eigen::Index rows = name.starts_with("clutter") ? marked.size() : a->cloud.size();
    const double tolerance = name.starts_with("combined")    ? 0.01 * diagonal
                             : name.starts_with("quantized") ? 0.005 * diagonal
                                                             : 1e-9 * diagonal;
    const AffineTransform back = Inverse(a->original_to_suspect);
    double worst = 0;
    for (Eigen::Index r = 0; r < rows; ++r) {
      const Eigen::Vector3d p = back.Apply(Eigen::Vector3d(a->cloud.positions.row(r).transpose()));
      worst = std::max(worst, std::sqrt(tree->Nearest(p).distance2));
    }
    EXPECT_LT(worst, tolerance);
  }
  EXPECT_FALSE(MakeWildSuspect(marked, "blur", 1).ok());
}

TEST(WildBenchTest, RejectsBadOptions) {
  std::ostringstream out, log;
  WildBenchOptions options;
  options.model = "x.ply";
  options.seeds = 0;
  EXPECT_EQ(RunWildBench(options, out, log).code(), StatusCode::kInvalidArgument);
  options.seeds = 1;
  options.strength = 0;
  EXPECT_EQ(RunWildBench(options, out, log).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace pointmark::lab
