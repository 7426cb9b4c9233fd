#include "core/spectral/ldlt_solver.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <cassert>

namespace pointmark {

Result<LdltSolver> LdltSolver::Create(const Eigen::SparseMatrix<double>& a) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>> factor(
      a);
  if (factor.info() != Eigen::Success || !(factor.vectorD().minCoeff() > 0)) {
    return InvalidArgument("matrix is not positive definite (LDL^T has a pivot <= 0)");
  }
  LdltSolver out;
  const Eigen::Index n = a.rows();
  const auto& indices = factor.permutationP().indices();
  out.permutation_.assign(indices.data(), indices.data() + n);
  out.inverse_pivot_ = factor.vectorD().cwiseInverse();
  // Eigen's L has a unit diagonal that it does not store; keep only the strictly lower part anyway.
  const Eigen::SparseMatrix<double> lower = factor.matrixL();
  out.column_start_.reserve(n + 1);
  out.row_.reserve(lower.nonZeros());
  out.value_.reserve(lower.nonZeros());
  for (Eigen::Index col = 0; col < n; ++col) {
    out.column_start_.push_back(static_cast<int>(out.row_.size()));
    for (Eigen::SparseMatrix<double>::InnerIterator it(lower, col); it; ++it) {
      if (it.row() <= col) continue;
      out.row_.push_back(static_cast<int>(it.row()));
      out.value_.push_back(it.value());
    }
  }
  out.column_start_.push_back(static_cast<int>(out.row_.size()));
  return out;
}

void LdltSolver::Solve(Eigen::Ref<const Eigen::VectorXd> b, Eigen::Ref<Eigen::VectorXd> x) const {
  const int n = static_cast<int>(size());
  assert(b.size() == n && x.size() == n);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) y[permutation_[i]] = b[i];
  const int* start = column_start_.data();
  const int* row = row_.data();
  const double* value = value_.data();
  // L y' = y, by columns: each entry scatters into the rows below it.
  for (int j = 0; j < n; ++j) {
    const double yj = y[j];
    for (int q = start[j]; q < start[j + 1]; ++q) y[row[q]] -= value[q] * yj;
  }
  y.array() *= inverse_pivot_.array();
  // L^T y' = y, by columns of L (rows of L^T): a dot product per entry, split
  // into four independent sums so the multiply-adds overlap.
  for (int j = n - 1; j >= 0; --j) {
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    int q = start[j];
    const int end = start[j + 1];
    for (; q + 4 <= end; q += 4) {
      s0 += value[q] * y[row[q]];
      s1 += value[q + 1] * y[row[q + 1]];
      s2 += value[q + 2] * y[row[q + 2]];
      s3 += value[q + 3] * y[row[q + 3]];
    }
    for (; q < end; ++q) s0 += value[q] * y[row[q]];
    y[j] -= (s0 + s1) + (s2 + s3);
  }
  for (int i = 0; i < n; ++i) x[i] = y[permutation_[i]];
}

}  // namespace pointmark
