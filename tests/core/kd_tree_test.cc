#include "core/geometry/kd_tree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace pointmark {
namespace {

Eigen::MatrixX3d RandomPoints(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

std::vector<double> BruteForceDistances(const Eigen::MatrixX3d& p, const Eigen::Vector3d& q) {
  std::vector<double> d(p.rows());
  for (Eigen::Index i = 0; i < p.rows(); ++i) d[i] = (p.row(i).transpose() - q).squaredNorm();
  std::sort(d.begin(), d.end());
  return d;
}

TEST(KdTreeTest, KnnMatchesBruteForce) {
  const Eigen::MatrixX3d p = RandomPoints(2000, 7);
  auto tree = KdTree::Build(p);
  ASSERT_TRUE(tree.ok());
  const Eigen::MatrixX3d queries = RandomPoints(50, 8);
  for (Eigen::Index q = 0; q < queries.rows(); ++q) {
    const Eigen::Vector3d query = queries.row(q).transpose();
    const auto expected = BruteForceDistances(p, query);
    const auto got = tree->Knn(query, 12);
    ASSERT_EQ(got.size(), 12u);
    for (size_t i = 0; i < got.size(); ++i) {
      EXPECT_DOUBLE_EQ(got[i].distance2, expected[i]);
      EXPECT_DOUBLE_EQ((p.row(got[i].index).transpose() - query).squaredNorm(), got[i].distance2);
    }
  }
}

TEST(KdTreeTest, RadiusMatchesBruteForce) {
  const Eigen::MatrixX3d p = RandomPoints(1500, 9);
  auto tree = KdTree::Build(p);
  ASSERT_TRUE(tree.ok());
  const Eigen::Vector3d q(0.1, -0.2, 0.3);
  const double r = 0.25;
  const auto all = BruteForceDistances(p, q);
  const size_t expected =
      std::count_if(all.begin(), all.end(), [&](double d) { return d <= r * r; });
  const auto got = tree->Radius(q, r);
  EXPECT_EQ(got.size(), expected);
  EXPECT_TRUE(std::is_sorted(got.begin(), got.end(), [](const Neighbor& a, const Neighbor& b) {
    return a.distance2 < b.distance2;
  }));
}

TEST(KdTreeTest, KnnCapsAtPointCountAndNearestIsFirst) {
  const Eigen::MatrixX3d p = RandomPoints(5, 3);
  auto tree = KdTree::Build(p);
  ASSERT_TRUE(tree.ok());
  const Eigen::Vector3d q = p.row(2).transpose();
  EXPECT_EQ(tree->Knn(q, 50).size(), 5u);
  EXPECT_EQ(tree->Nearest(q).index, 2);
  EXPECT_DOUBLE_EQ(tree->Nearest(q).distance2, 0.0);
}

TEST(KdTreeTest, RejectsEmptyAndNonFinite) {
  EXPECT_EQ(KdTree::Build(Eigen::MatrixX3d(0, 3)).status().code(), StatusCode::kInvalidArgument);
  Eigen::MatrixX3d p = RandomPoints(10, 1);
  p(4, 1) = std::numeric_limits<double>::quiet_NaN();
  auto r = KdTree::Build(p);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("point 4"), std::string::npos);
}

}  // namespace
}  // namespace pointmark
