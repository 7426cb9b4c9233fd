// The patch graph of docs/method.md embedding step 2: symmetric k-nearest-neighbour graph
// and its combinatorial Laplacian.
//
// Thread safety: free functions without shared state; safe to call
// concurrently on different (or the same, const) inputs.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "base/status.h"

namespace pointmark {

// Neighbour counts the graph accepts (the paper uses 6..12, default 8).
inline constexpr int kMinGraphNeighbors = 1;
inline constexpr int kMaxGraphNeighbors = 64;

// Symmetric kNN graph of a patch: i~j if j is among i's k nearest points
// (excluding i itself, by index, so duplicate points are neighbours of each
// other) or vice versa. Returns the combinatorial Laplacian L = D - A
// (L_ii = degree of i, which can exceed k; L_ij = -1 for i~j; 0 otherwise),
// a x a, symmetric, column-major and compressed, with the diagonal always
// stored. Ties in distance are broken by the kd-tree's deterministic order.
//
// Fails with kInvalidArgument when the patch has fewer than k+1 points, k is
// outside [1, 64], or a coordinate is non-finite.
Result<Eigen::SparseMatrix<double>> BuildKnnLaplacian(const Eigen::MatrixX3d& points, int k);

// Component label (0-based, numbered by smallest member index) of every vertex
// of the graph whose Laplacian (or any matrix with the same pattern) is
// `laplacian`: i and j are connected when a stored off-diagonal entry (i, j)
// or (j, i) is non-zero. Union-find, O(nnz * alpha(a)).
std::vector<int> ConnectedComponentLabels(const Eigen::SparseMatrix<double>& laplacian);

// Number of connected components of that graph (a square matrix of size 0 has 0).
int CountConnectedComponents(const Eigen::SparseMatrix<double>& laplacian);

}  // namespace pointmark
