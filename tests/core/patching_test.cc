#include "core/patching.h"

#include <Eigen/Eigenvalues>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>

namespace pointmark {
namespace {

Eigen::MatrixX3d Cloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << 4 * u(rng), u(rng), 0.2 * u(rng);
  return p;
}

TEST(PatchingTest, PatchesPartitionTheCloudWithinSizeBounds) {
  const Eigen::MatrixX3d p = Cloud(10007, 1);
  for (int target : {480, 1000, 1680, 5003, 10007}) {
    auto patches = BuildPatches(p, target);
    ASSERT_TRUE(patches.ok());
    std::vector<int> seen(p.rows(), 0);
    for (const auto& patch : *patches) {
      EXPECT_GE(patch.size(), static_cast<size_t>(target));
      EXPECT_LT(patch.size(), 2u * target);
      EXPECT_TRUE(std::is_sorted(patch.begin(), patch.end()));
      for (int32_t i : patch) ++seen[i];
    }
    for (int s : seen) ASSERT_EQ(s, 1);
  }
}

TEST(PatchingTest, SplitsAlongThePrincipalAxis) {
  // The cloud is longest along x: the first split separates low x from high x.
  const Eigen::MatrixX3d p = Cloud(4000, 2);
  auto patches = BuildPatches(p, 1000);
  ASSERT_TRUE(patches.ok());
  ASSERT_EQ(patches->size(), 4u);
  double max_first = -1e9, min_last = 1e9;
  for (int32_t i : (*patches)[0]) max_first = std::max(max_first, p(i, 0));
  for (int32_t i : (*patches)[3]) min_last = std::min(min_last, p(i, 0));
  EXPECT_LT(max_first, min_last);
}

TEST(PatchingTest, IsDeterministic) {
  const Eigen::MatrixX3d p = Cloud(5000, 3);
  EXPECT_EQ(*BuildPatches(p, 700), *BuildPatches(p, 700));
}

// Regression: the axis's sign was whatever the 3x3 eigensolver returned, and
// it decides which half of an odd set keeps the median point, so a SciPy
// rewrite (or another Eigen) made other patches from the same points. Now the
// lower half is the floor(n/2) points lowest along the axis whose largest
// component is positive, in every orientation.
TEST(PatchingTest, RegressionAxisSignOfTheEigensolverDoesNotMoveTheMedianPoint) {
  const int n = 201;  // one split: 100 and 101 points
  for (int turn = 0; turn < 24; ++turn) {
    const double t = 2 * M_PI * turn / 24;
    const Eigen::Vector3d axis(std::cos(t), std::sin(t), 0);
    const Eigen::Vector3d side(-std::sin(t), std::cos(t), 0);
    const Eigen::MatrixX3d base = Cloud(n, 10 + turn);
    Eigen::MatrixX3d p(n, 3);
    for (int i = 0; i < n; ++i) {
      p.row(i) = base(i, 0) * axis.transpose() + base(i, 1) * side.transpose() +
                 base(i, 2) * Eigen::RowVector3d::UnitZ();
    }
    // The oracle: the sample's own principal axis (its covariance's top
    // eigenvector), whichever sign the solver gives, then the rule.
    const Eigen::RowVector3d mean = p.colwise().mean();
    const Eigen::MatrixX3d centered = p.rowwise() - mean;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(centered.transpose() * centered);
    Eigen::Vector3d canonical = solver.eigenvectors().col(2);
    ASSERT_GT(std::abs(canonical.dot(axis)), 0.99);
    Eigen::Index largest = 0;
    canonical.cwiseAbs().maxCoeff(&largest);
    if (canonical[largest] < 0) canonical = -canonical;
    std::vector<std::pair<double, int32_t>> along(n);
    for (int i = 0; i < n; ++i) along[i] = {p.row(i).dot(canonical), i};
    std::sort(along.begin(), along.end());
    std::vector<int32_t> lower;
    for (int i = 0; i < n / 2; ++i) lower.push_back(along[i].second);
    std::sort(lower.begin(), lower.end());

    auto patches = BuildPatches(p, 100);
    ASSERT_TRUE(patches.ok());
    ASSERT_EQ(patches->size(), 2u);
    EXPECT_EQ((*patches)[0], lower) << "orientation " << turn << " of 24";
  }
}

TEST(PatchingTest, TooFewPointsNamesTheNumbers) {
  auto r = BuildPatches(Cloud(900, 4), 1680);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "cloud has 900 points, a patch needs at least 1680");
}

}  // namespace
}  // namespace pointmark
