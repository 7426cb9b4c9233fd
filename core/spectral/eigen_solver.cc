#include "core/spectral/eigen_solver.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "core/geometry/knn_graph.h"
#include "core/spectral/shift_invert_lanczos.h"
#include "core/spectral/spectrum_slicing.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// The smallest eigenpairs of one connected block, increasing.
struct BlockPairs {
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;    // block size x values.size()
  Eigen::VectorXd residuals;  // ||B v_j - lambda_j v_j|| on the block
  int steps = 0;
  int runs = 0;
  bool certified = true;
};

Status Validate(const SparseMatrix& m, int count, const EigenSolverOptions& options) {
  if (m.rows() != m.cols()) {
    return InvalidArgument("eigen solver: matrix is " + std::to_string(m.rows()) + " x " +
                           std::to_string(m.cols()) + ", must be square");
  }
  const Eigen::Index a = m.rows();
  if (count < 1 || count >= a) {
    return InvalidArgument("eigen solver: count = " + std::to_string(count) +
                           " must satisfy 1 <= count < size = " + std::to_string(a));
  }
  if (!(options.shift < 0) || !std::isfinite(options.shift)) {
    return InvalidArgument("eigen solver: shift = " + std::to_string(options.shift) +
                           " must be finite and < 0 (the Laplacian is singular)");
  }
  if (!(options.tolerance > 0 && options.tolerance < 1)) {
    return InvalidArgument("eigen solver: tolerance = " + std::to_string(options.tolerance) +
                           " must be in (0, 1)");
  }
  if (options.max_iterations < 1) {
    return InvalidArgument("eigen solver: max_iterations = " +
                           std::to_string(options.max_iterations) + " must be >= 1");
  }
  if (options.subspace != 0 && options.subspace <= count) {
    return InvalidArgument("eigen solver: subspace = " + std::to_string(options.subspace) +
                           " must be 0 (auto) or > count = " + std::to_string(count));
  }
  if (options.slices < 0) {
    return InvalidArgument("eigen solver: slices = " + std::to_string(options.slices) +
                           " must be >= 0");
  }
  if (options.dense_below < 0) {
    return InvalidArgument("eigen solver: dense_below = " + std::to_string(options.dense_below) +
                           " must be >= 0");
  }
  const SparseMatrix transpose = m.transpose();
  for (Eigen::Index col = 0; col < a; ++col) {
    for (SparseMatrix::InnerIterator it(m, col); it; ++it) {
      if (!std::isfinite(it.value())) {
        return InvalidArgument("eigen solver: entry (" + std::to_string(it.row()) + ", " +
                               std::to_string(col) + ") is not finite");
      }
    }
  }
  const double asymmetry = (m - transpose).cwiseAbs().sum();
  const double scale = m.cwiseAbs().sum();
  if (asymmetry > 1e-14 * scale) {
    return InvalidArgument("eigen solver: matrix is not symmetric (sum |L - L^T| = " +
                           std::to_string(asymmetry) + ")");
  }
  return Status::Ok();
}

Result<BlockPairs> SolveDense(const SparseMatrix& block, int count, double shift) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> dense(Eigen::MatrixXd(block),
                                                       Eigen::ComputeEigenvectors);
  if (dense.info() != Eigen::Success) {
    return Internal("dense eigensolver failed on a block of " + std::to_string(block.rows()));
  }
  // Same precondition as the shift-invert path, so both paths accept the same matrices.
  if (dense.eigenvalues()[0] <= shift) {
    return InvalidArgument("matrix has an eigenvalue at or below the shift " +
                           std::to_string(shift) + ": it must be positive semi-definite");
  }
  BlockPairs out{
      dense.eigenvalues().head(count), dense.eigenvectors().leftCols(count), {}, 0, 0, true};
  out.residuals = EigenResiduals(block, out.values, out.vectors);
  return out;
}

Result<BlockPairs> SolveBlock(const SparseMatrix& block, int count,
                              const EigenSolverOptions& options) {
  const int size = static_cast<int>(block.rows());
  count = std::min(count, size);
  // A fixed subspace applies to every block, but must exceed what that block is asked for.
  const int subspace = options.subspace > 0 ? std::min(std::max(options.subspace, count + 1), size)
                                            : AutoLanczosSubspace(count, size);
  if (size < options.dense_below || subspace >= size || count >= size) {
    return SolveDense(block, count, options.shift);
  }
  LanczosSettings settings;
  settings.shift = options.shift;
  settings.tolerance = options.tolerance;
  settings.max_checks = options.max_iterations;
  settings.initial_subspace = subspace;
  const int slices = options.slices > 0 ? options.slices : std::clamp(count / 72, 1, 4);
  PM_ASSIGN_OR_RETURN(SlicedPairs sliced, SlicedLanczos(block, count, settings, slices));
  LanczosPairs& pairs = sliced.pairs;
  return BlockPairs{std::move(pairs.values),
                    std::move(pairs.vectors),
                    std::move(pairs.residuals),
                    pairs.steps,
                    sliced.slices,
                    sliced.certified_count == count};
}

// Rows/columns `members` of m (members sorted), as a compressed matrix.
SparseMatrix ExtractBlock(const SparseMatrix& m, const std::vector<int>& members,
                          const std::vector<int>& local_index) {
  const int size = static_cast<int>(members.size());
  SparseMatrix block(size, size);
  std::vector<Eigen::Triplet<double>> triplets;
  for (int local_col = 0; local_col < size; ++local_col) {
    for (SparseMatrix::InnerIterator it(m, members[local_col]); it; ++it) {
      triplets.emplace_back(local_index[it.row()], local_col, it.value());
    }
  }
  block.setFromTriplets(triplets.begin(), triplets.end());
  block.makeCompressed();
  return block;
}

// Flips v so that its entry of largest magnitude (the first such) is positive.
void CanonicalizeSign(Eigen::Ref<Eigen::VectorXd> v) {
  Eigen::Index best = 0;
  for (Eigen::Index i = 1; i < v.size(); ++i) {
    if (std::abs(v[i]) > std::abs(v[best])) best = i;
  }
  if (v[best] < 0) v = -v;
}

}  // namespace

Result<EigenPairs> SmallestEigenpairs(const SparseMatrix& laplacian, int count,
                                      const EigenSolverOptions& options) {
  PM_RETURN_IF_ERROR(Validate(laplacian, count, options));
  const int a = static_cast<int>(laplacian.rows());

  const std::vector<int> labels = ConnectedComponentLabels(laplacian);
  const int components = 1 + *std::max_element(labels.begin(), labels.end());
  std::vector<std::vector<int>> members(components);
  std::vector<int> local_index(a);
  for (int i = 0; i < a; ++i) {
    local_index[i] = static_cast<int>(members[labels[i]].size());
    members[labels[i]].push_back(i);
  }

  // Solve each block for a share of `count` proportional to its size (Weyl's
  // law: for equal sampling density, eigenvalue counts below a level grow with
  // area), then widen any block whose largest computed eigenvalue lies below
  // the merged count-th: only then could it hide a smaller one.
  std::vector<SparseMatrix> blocks(components);
  std::vector<BlockPairs> solved(components);
  std::vector<int> wanted(components);
  std::vector<bool> stale(components, true);
  for (int c = 0; c < components; ++c) {
    const int size = static_cast<int>(members[c].size());
    blocks[c] = components == 1 ? laplacian : ExtractBlock(laplacian, members[c], local_index);
    wanted[c] = components == 1
                    ? count
                    : std::min<int>(size, (static_cast<long>(count) * size + a - 1) / a + 1);
  }
  struct Entry {
    double value;
    int component;
    int column;
  };
  std::vector<Entry> merged;
  int steps = 0, runs = 0;
  bool certified = true;
  while (true) {
    for (int c = 0; c < components; ++c) {
      if (!stale[c]) continue;
      auto pairs = SolveBlock(blocks[c], wanted[c], options);
      if (!pairs.ok()) {
        return components == 1 ? pairs.status()
                               : pairs.status().WithContext("component " + std::to_string(c) +
                                                            " of " + std::to_string(components));
      }
      steps += pairs->steps;
      runs += pairs->runs;
      certified = certified && pairs->certified;
      solved[c] = std::move(pairs).value();
      stale[c] = false;
    }
    merged.clear();
    for (int c = 0; c < components; ++c) {
      for (int j = 0; j < solved[c].values.size(); ++j)
        merged.push_back({solved[c].values[j], c, j});
    }
    // Ties keep component then column order, so the choice among equal values is deterministic.
    std::stable_sort(merged.begin(), merged.end(),
                     [](const Entry& x, const Entry& y) { return x.value < y.value; });
    const double threshold = merged[count - 1].value;
    bool widened = false;
    for (int c = 0; c < components; ++c) {
      const int size = static_cast<int>(members[c].size());
      if (wanted[c] < size && solved[c].values[wanted[c] - 1] < threshold) {
        wanted[c] = std::min(size, 2 * wanted[c]);
        stale[c] = true;
        widened = true;
      }
    }
    if (!widened) break;
  }

  // The blocks are decoupled, so a pair's residual on its block is its
  // residual on the input matrix: zero rows add nothing, and a sign flip is exact.
  EigenPairs out;
  out.values.resize(count);
  if (components == 1) {
    out.vectors = std::move(solved[0].vectors);  // already count columns, in order
  } else {
    out.vectors = Eigen::MatrixXd::Zero(a, count);
  }
  for (int j = 0; j < count; ++j) {
    const Entry& e = merged[j];
    out.values[j] = e.value;
    out.max_residual = std::max(out.max_residual, solved[e.component].residuals[e.column]);
    if (components > 1) {
      const Eigen::MatrixXd& local = solved[e.component].vectors;
      const std::vector<int>& rows = members[e.component];
      for (size_t r = 0; r < rows.size(); ++r) out.vectors(rows[r], j) = local(r, e.column);
    }
    CanonicalizeSign(out.vectors.col(j));
  }
  out.iterations = steps;
  out.runs = runs;
  out.certified = certified;
  return out;
}

}  // namespace pointmark
