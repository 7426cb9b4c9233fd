#include "core/geometry/knn_graph.h"

#include <algorithm>
#include <numeric>
#include <string>
#include <utility>

#include "core/geometry/kd_tree.h"

namespace pointmark {
namespace {

// Union-find with path halving and union by size.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), 0);
  }
  int Find(int x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

 private:
  std::vector<int> parent_;
  std::vector<int> size_;
};

}  // namespace

Result<Eigen::SparseMatrix<double>> BuildKnnLaplacian(const Eigen::MatrixX3d& points, int k) {
  if (k < kMinGraphNeighbors || k > kMaxGraphNeighbors) {
    return InvalidArgument("kNN graph: k = " + std::to_string(k) + " is outside [" +
                           std::to_string(kMinGraphNeighbors) + ", " +
                           std::to_string(kMaxGraphNeighbors) + "]");
  }
  const Eigen::Index a = points.rows();
  if (a < k + 1) {
    return InvalidArgument("kNN graph: patch has " + std::to_string(a) +
                           " points, needs k+1 = " + std::to_string(k + 1));
  }
  PM_ASSIGN_OR_RETURN(KdTree tree, KdTree::Build(points));  // also rejects non-finite points

  // Undirected edges (min, max), from every point's k nearest others.
  std::vector<std::pair<int, int>> edges;
  edges.reserve(static_cast<size_t>(a) * k);
  std::vector<Neighbor> found;
  for (int i = 0; i < static_cast<int>(a); ++i) {
    tree.Knn(points.row(i).transpose(), k + 1, &found);
    // Drop i itself; with duplicates it may not come first, or not at all
    // (then the farthest of the k+1 is the one too many).
    auto self =
        std::find_if(found.begin(), found.end(), [i](const Neighbor& n) { return n.index == i; });
    if (self != found.end()) {
      found.erase(self);
    } else {
      found.pop_back();
    }
    for (const Neighbor& n : found) edges.emplace_back(std::min(i, n.index), std::max(i, n.index));
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  std::vector<double> degree(a, 0.0);
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(2 * edges.size() + a);
  for (const auto& [i, j] : edges) {
    triplets.emplace_back(i, j, -1.0);
    triplets.emplace_back(j, i, -1.0);
    degree[i] += 1.0;
    degree[j] += 1.0;
  }
  for (Eigen::Index i = 0; i < a; ++i) triplets.emplace_back(i, i, degree[i]);
  Eigen::SparseMatrix<double> laplacian(a, a);
  laplacian.setFromTriplets(triplets.begin(), triplets.end());
  laplacian.makeCompressed();
  return laplacian;
}

std::vector<int> ConnectedComponentLabels(const Eigen::SparseMatrix<double>& laplacian) {
  const int n = static_cast<int>(laplacian.outerSize());
  DisjointSets sets(n);
  for (int col = 0; col < n; ++col) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(laplacian, col); it; ++it) {
      const int row = static_cast<int>(it.row());
      if (row != col && it.value() != 0.0 && row < n) sets.Union(row, col);
    }
  }
  // Number roots in order of first appearance, i.e. by smallest member index.
  std::vector<int> root_label(n, -1);
  std::vector<int> labels(n);
  int next = 0;
  for (int i = 0; i < n; ++i) {
    const int root = sets.Find(i);
    if (root_label[root] < 0) root_label[root] = next++;
    labels[i] = root_label[root];
  }
  return labels;
}

int CountConnectedComponents(const Eigen::SparseMatrix<double>& laplacian) {
  const std::vector<int> labels = ConnectedComponentLabels(laplacian);
  return labels.empty() ? 0 : 1 + *std::max_element(labels.begin(), labels.end());
}

}  // namespace pointmark
