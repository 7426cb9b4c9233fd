#include "core/patching.h"

#include <gtest/gtest.h>

#include <random>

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

TEST(PatchingTest, TooFewPointsNamesTheNumbers) {
  auto r = BuildPatches(Cloud(900, 4), 1680);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "cloud has 900 points, a patch needs at least 1680");
}

}  // namespace
}  // namespace pointmark
