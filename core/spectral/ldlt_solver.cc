#include "core/spectral/ldlt_solver.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <string>

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;
using EigenLdlt = Eigen::SimplicialLDLT<SparseMatrix, Eigen::Lower, Eigen::AMDOrdering<int>>;

}  // namespace

double ColumnSumNorm(const SparseMatrix& m) {
  double norm = 0;
  for (Eigen::Index col = 0; col < m.outerSize(); ++col) {
    double sum = 0;
    for (SparseMatrix::InnerIterator it(m, col); it; ++it) sum += std::abs(it.value());
    norm = std::max(norm, sum);
  }
  return norm;
}

void LdltSolver::Compress(const SparseMatrix& m, bool keep_below, Strict* out) {
  const Eigen::Index n = m.cols();
  out->start.reserve(n + 1);
  out->index.reserve(m.nonZeros());
  out->value.reserve(m.nonZeros());
  for (Eigen::Index col = 0; col < n; ++col) {
    out->start.push_back(static_cast<int>(out->index.size()));
    for (SparseMatrix::InnerIterator it(m, col); it; ++it) {
      if (keep_below ? it.row() <= col : it.row() >= col) continue;
      out->index.push_back(static_cast<int>(it.row()));
      out->value.push_back(it.value());
    }
  }
  out->start.push_back(static_cast<int>(out->index.size()));
}

namespace {

// sum_q value[q] * y[index[q]] over q in [begin, end), in four independent
// partial sums so that the multiply-adds overlap.
double SparseDot(const int* index, const double* value, int begin, int end, const double* y) {
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  int q = begin;
  for (; q + 4 <= end; q += 4) {
    s0 += value[q] * y[index[q]];
    s1 += value[q + 1] * y[index[q + 1]];
    s2 += value[q + 2] * y[index[q + 2]];
    s3 += value[q + 3] * y[index[q + 3]];
  }
  for (; q < end; ++q) s0 += value[q] * y[index[q]];
  return (s0 + s1) + (s2 + s3);
}

}  // namespace

template <typename Factor>
LdltSolver LdltSolver::FromFactor(const Factor& factor, Eigen::Index n) {
  LdltSolver out;
  const auto& indices = factor.permutationP().indices();
  out.permutation_.assign(indices.data(), indices.data() + n);
  out.inverse_pivot_ = factor.vectorD().cwiseInverse();
  out.negative_pivots_ = static_cast<int>((factor.vectorD().array() < 0).count());
  // Eigen's L has a unit diagonal that it does not store; keep only the
  // strictly lower part anyway, by rows for L y' = y and by columns for
  // L^T y' = y: both are then dot products (gathers), which overlap far
  // better than a column-wise scatter.
  const SparseMatrix lower = factor.matrixL();
  const SparseMatrix upper = lower.transpose();  // column i = row i of L
  Compress(upper, /*keep_below=*/false, &out.by_row_);
  Compress(lower, /*keep_below=*/true, &out.by_column_);
  return out;
}

Result<LdltSolver> LdltSolver::Create(const SparseMatrix& a) {
  EigenLdlt factor(a);
  if (factor.info() != Eigen::Success || !(factor.vectorD().minCoeff() > 0)) {
    return InvalidArgument("matrix is not positive definite (LDL^T has a pivot <= 0)");
  }
  return FromFactor(factor, a.rows());
}

void LdltSolver::Solve(Eigen::Ref<const Eigen::VectorXd> b, Eigen::Ref<Eigen::VectorXd> x) const {
  const int n = static_cast<int>(size());
  assert(b.size() == n && x.size() == n);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) y[permutation_[i]] = b[i];
  // L y' = y, row by row.
  const Strict& r = by_row_;
  for (int i = 0; i < n; ++i) {
    y[i] -= SparseDot(r.index.data(), r.value.data(), r.start[i], r.start[i + 1], y.data());
  }
  y.array() *= inverse_pivot_.array();
  // L^T y' = y, by columns of L (rows of L^T), last first.
  const Strict& c = by_column_;
  for (int j = n - 1; j >= 0; --j) {
    y[j] -= SparseDot(c.index.data(), c.value.data(), c.start[j], c.start[j + 1], y.data());
  }
  for (int i = 0; i < n; ++i) x[i] = y[permutation_[i]];
}

struct ShiftedFactorizations::Impl {
  EigenLdlt factor;
  bool analyzed = false;
};

ShiftedFactorizations::ShiftedFactorizations(const SparseMatrix& b)
    : impl_(std::make_unique<Impl>()), shifted_(b) {
  const Eigen::Index n = b.rows();
  for (Eigen::Index i = 0; i < n; ++i) shifted_.coeffRef(i, i) += 0;  // store every diagonal entry
  shifted_.makeCompressed();
  diagonal_.resize(n);
  base_diagonal_.resize(n);
  for (Eigen::Index col = 0; col < n; ++col) {
    const int begin = shifted_.outerIndexPtr()[col], end = shifted_.outerIndexPtr()[col + 1];
    const int* rows = shifted_.innerIndexPtr();
    const int at = static_cast<int>(std::lower_bound(rows + begin, rows + end, col) - rows);
    diagonal_[col] = at;
    base_diagonal_[col] = shifted_.valuePtr()[at];
  }
  norm_ = ColumnSumNorm(shifted_);
}

ShiftedFactorizations::ShiftedFactorizations(ShiftedFactorizations&&) noexcept = default;
ShiftedFactorizations::~ShiftedFactorizations() = default;

Status ShiftedFactorizations::Refactor(double sigma) {
  for (size_t col = 0; col < diagonal_.size(); ++col) {
    shifted_.valuePtr()[diagonal_[col]] = base_diagonal_[static_cast<Eigen::Index>(col)] - sigma;
  }
  if (!impl_->analyzed) {
    impl_->factor.analyzePattern(shifted_);
    impl_->analyzed = true;
  }
  impl_->factor.factorize(shifted_);
  const double smallest =
      impl_->factor.info() == Eigen::Success ? impl_->factor.vectorD().cwiseAbs().minCoeff() : 0;
  if (!(smallest > 1e-13 * norm_)) {
    return FailedPrecondition("LDL^T of B - sigma I at sigma = " + std::to_string(sigma) +
                              " has a pivot of " + std::to_string(smallest) +
                              ", too small to factor without pivoting: move the shift");
  }
  return Status::Ok();
}

Result<LdltSolver> ShiftedFactorizations::Factor(double sigma) {
  PM_RETURN_IF_ERROR(Refactor(sigma));
  return LdltSolver::FromFactor(impl_->factor, shifted_.rows());
}

Result<int> ShiftedFactorizations::CountBelow(double sigma) {
  PM_RETURN_IF_ERROR(Refactor(sigma));
  return static_cast<int>((impl_->factor.vectorD().array() < 0).count());
}

}  // namespace pointmark
