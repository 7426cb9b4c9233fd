#include "core/geometry/knn_graph.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <utility>
#include <vector>

namespace pointmark {
namespace {

Eigen::MatrixX3d RandomCube(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

// Undirected edges of the symmetric kNN graph, by brute force.
std::set<std::pair<int, int>> BruteForceEdges(const Eigen::MatrixX3d& p, int k) {
  std::set<std::pair<int, int>> edges;
  const int n = static_cast<int>(p.rows());
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> d;
    for (int j = 0; j < n; ++j) {
      if (j != i) d.emplace_back((p.row(i) - p.row(j)).squaredNorm(), j);
    }
    std::sort(d.begin(), d.end());
    for (int t = 0; t < k; ++t) edges.emplace(std::min(i, d[t].second), std::max(i, d[t].second));
  }
  return edges;
}

TEST(KnnGraphTest, MatchesBruteForceNeighbourSets) {
  for (int k : {1, 6, 8, 12}) {
    const Eigen::MatrixX3d p = RandomCube(400, 11 + k);
    auto laplacian = BuildKnnLaplacian(p, k);
    ASSERT_TRUE(laplacian.ok()) << laplacian.status().ToString();
    const Eigen::SparseMatrix<double>& l = *laplacian;
    ASSERT_EQ(l.rows(), 400);
    ASSERT_EQ(l.cols(), 400);
    EXPECT_TRUE(l.isCompressed());

    std::set<std::pair<int, int>> got;
    std::vector<double> degree(400, 0.0);
    for (int col = 0; col < l.outerSize(); ++col) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(l, col); it; ++it) {
        const int row = static_cast<int>(it.row());
        if (row == col) continue;
        EXPECT_EQ(it.value(), -1.0);
        EXPECT_EQ(l.coeff(col, row), -1.0) << "not symmetric at " << row << "," << col;
        degree[col] += 1;
        if (row < col) got.emplace(row, col);
      }
    }
    EXPECT_EQ(got, BruteForceEdges(p, k)) << "k = " << k;
    int above_k = 0;
    for (int i = 0; i < 400; ++i) {
      EXPECT_EQ(l.coeff(i, i), degree[i]);
      EXPECT_GE(degree[i], k);
      above_k += degree[i] > k;
    }
    // Symmetrization makes some degrees exceed k.
    EXPECT_GT(above_k, 0);
    const Eigen::VectorXd row_sums = l * Eigen::VectorXd::Ones(400);
    EXPECT_EQ(row_sums.cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(KnnGraphTest, DuplicatePointsAreNeighbours) {
  Eigen::MatrixX3d p = RandomCube(50, 3);
  p.row(10) = p.row(20);
  p.row(30) = p.row(20);
  auto laplacian = BuildKnnLaplacian(p, 4);
  ASSERT_TRUE(laplacian.ok()) << laplacian.status().ToString();
  EXPECT_EQ(laplacian->coeff(10, 20), -1.0);
  EXPECT_EQ(laplacian->coeff(20, 30), -1.0);
  EXPECT_EQ(laplacian->coeff(10, 30), -1.0);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(laplacian->coeff(i, i) > 0, true);
  EXPECT_EQ((*laplacian * Eigen::VectorXd::Ones(50)).cwiseAbs().maxCoeff(), 0.0);

  // All points identical: k+1 of them, each linked to all others.
  const Eigen::MatrixX3d same = Eigen::MatrixX3d::Constant(5, 3, 0.25);
  auto full = BuildKnnLaplacian(same, 4);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  for (int i = 0; i < 5; ++i) EXPECT_EQ(full->coeff(i, i), 4.0);
}

TEST(KnnGraphTest, CountsComponentsOfSeparatedClusters) {
  // Three clusters far apart (distance 100 vs. cluster radius 1), shuffled.
  const int per = 120;
  Eigen::MatrixX3d p(3 * per, 3);
  std::vector<int> truth(3 * per);
  const Eigen::MatrixX3d base = RandomCube(3 * per, 5);
  std::vector<int> order(3 * per);
  for (int i = 0; i < 3 * per; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), std::mt19937(9));
  for (int i = 0; i < 3 * per; ++i) {
    const int cluster = order[i] % 3;
    truth[i] = cluster;
    p.row(i) = base.row(i) + Eigen::RowVector3d(100.0 * cluster, 0, -50.0 * cluster);
  }
  auto laplacian = BuildKnnLaplacian(p, 8);
  ASSERT_TRUE(laplacian.ok());
  EXPECT_EQ(CountConnectedComponents(*laplacian), 3);
  const std::vector<int> labels = ConnectedComponentLabels(*laplacian);
  ASSERT_EQ(labels.size(), truth.size());
  for (size_t i = 0; i < labels.size(); ++i) {
    for (size_t j = i + 1; j < labels.size(); ++j) {
      ASSERT_EQ(labels[i] == labels[j], truth[i] == truth[j]) << i << " " << j;
    }
  }
  EXPECT_EQ(labels[0], 0);  // numbered by smallest member
}

TEST(KnnGraphTest, ComponentsOfHandBuiltMatrix) {
  // Path 0-1-2, isolated 3, edge 4-5 given only in one triangle.
  Eigen::SparseMatrix<double> m(6, 6);
  m.insert(0, 1) = -1;
  m.insert(1, 0) = -1;
  m.insert(1, 2) = -1;
  m.insert(2, 1) = -1;
  m.insert(5, 4) = -1;
  m.insert(3, 3) = 0;
  m.insert(0, 3) = 0.0;  // stored zero: not an edge
  m.makeCompressed();
  EXPECT_EQ(CountConnectedComponents(m), 3);
  EXPECT_EQ(ConnectedComponentLabels(m), (std::vector<int>{0, 0, 0, 1, 2, 2}));
  EXPECT_EQ(CountConnectedComponents(Eigen::SparseMatrix<double>(0, 0)), 0);
}

TEST(KnnGraphTest, RejectsBadArguments) {
  const Eigen::MatrixX3d p = RandomCube(9, 1);
  auto too_few = BuildKnnLaplacian(p, 9);
  ASSERT_FALSE(too_few.ok());
  EXPECT_EQ(too_few.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(too_few.status().message().find("9 points"), std::string::npos)
      << too_few.status().message();
  EXPECT_NE(too_few.status().message().find("10"), std::string::npos);
  EXPECT_TRUE(BuildKnnLaplacian(p, 8).ok());

  for (int k : {0, -3, 65}) {
    auto bad = BuildKnnLaplacian(RandomCube(100, 2), k);
    ASSERT_FALSE(bad.ok());
    EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(bad.status().message().find(std::to_string(k)), std::string::npos);
  }
  EXPECT_TRUE(BuildKnnLaplacian(RandomCube(100, 2), 64).ok());

  Eigen::MatrixX3d nan = RandomCube(30, 4);
  nan(17, 1) = std::numeric_limits<double>::quiet_NaN();
  auto non_finite = BuildKnnLaplacian(nan, 8);
  ASSERT_FALSE(non_finite.ok());
  EXPECT_EQ(non_finite.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(non_finite.status().message().find("17"), std::string::npos);
}

}  // namespace
}  // namespace pointmark
