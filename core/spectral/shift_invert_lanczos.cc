#include "core/spectral/shift_invert_lanczos.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "core/spectral/blas_lapack.h"
#include "core/spectral/tridiagonal_eigen.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// Deterministic start (and restart) vectors, uniform in [-0.5, 0.5): splitmix64
// is fully specified, so the basis does not depend on the standard library.
Eigen::VectorXd NextStartVector(Eigen::Index n, uint64_t* state) {
  Eigen::VectorXd v(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    *state += 0x9E3779B97F4A7C15ull;
    uint64_t z = *state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    v[i] = static_cast<double>(z >> 11) * 0x1.0p-53 - 0.5;
  }
  return v;
}

// Removes from w its components along the first `cols` columns of V, adding
// the coefficient along column `diag` to *alpha. Returns ||w||.
double Reorthogonalize(const Eigen::MatrixXd& basis, Eigen::Index cols, Eigen::Index diag,
                       Eigen::VectorXd* w, Eigen::VectorXd* scratch, double* alpha) {
  const auto v = basis.leftCols(cols);
  double norm = w->norm();
  for (int pass = 0; pass < 2; ++pass) {
    auto h = scratch->head(cols);
    blas::Gemv(/*transpose=*/true, 1.0, v, *w, 0.0, h);    // h = V^T w
    blas::Gemv(/*transpose=*/false, -1.0, v, h, 1.0, *w);  // w -= V h
    if (diag >= 0) *alpha += h[diag];
    const double after = w->norm();
    // One pass suffices unless it cancelled most of w ("twice is enough").
    const bool done = after > norm * M_SQRT1_2;
    norm = after;
    if (done) break;
  }
  return norm;
}

}  // namespace

Eigen::VectorXd EigenResiduals(const SparseMatrix& matrix, const Eigen::VectorXd& values,
                               const Eigen::MatrixXd& vectors) {
  Eigen::VectorXd residuals(values.size());
  Eigen::VectorXd r(matrix.rows());
  for (Eigen::Index j = 0; j < values.size(); ++j) {
    r.noalias() = matrix * vectors.col(j);
    r -= values[j] * vectors.col(j);
    residuals[j] = r.norm();
  }
  return residuals;
}

int AutoLanczosSubspace(int count, int size) {
  const int guess = static_cast<int>(std::ceil(1.85 * count)) + 30;
  return std::min(size, guess);
}

LanczosProcess::LanczosProcess(const SparseMatrix* block, double sigma, const LdltSolver* op)
    : block_(block), sigma_(sigma), op_(op), n_(block->rows()), w_(block->rows()) {
  basis_.resize(n_, 1);
  basis_.col(0) = NextStartVector(n_, &start_state_).normalized();
}

void LanczosProcess::ExtendTo(Eigen::Index target) {
  target = std::min(target, n_);
  if (basis_.cols() < target + 1) {
    // Room for a few extensions up front: growing the basis copies all of it.
    const Eigen::Index cols = std::min(n_ + 1, target + 1 + std::max<Eigen::Index>(64, target / 4));
    basis_.conservativeResize(Eigen::NoChange, cols);
    alpha_.conservativeResize(cols);
    beta_.conservativeResize(cols);
    scratch_.resize(cols);
  }
  while (steps_ < target) {
    const Eigen::Index j = steps_;
    op_->Solve(basis_.col(j), w_);
    if (j > 0) w_ -= beta_[j - 1] * basis_.col(j - 1);
    alpha_[j] = basis_.col(j).dot(w_);
    w_ -= alpha_[j] * basis_.col(j);
    beta_[j] = Reorthogonalize(basis_, j + 1, j, &w_, &scratch_, &alpha_[j]);
    t_norm_ = std::max({t_norm_, std::abs(alpha_[j]), beta_[j]});
    ++steps_;
    if (steps_ == n_) break;  // the basis spans everything; there is no next vector
    if (beta_[j] > t_norm_ * std::numeric_limits<double>::epsilon() * std::sqrt(double(n_))) {
      basis_.col(j + 1) = w_ / beta_[j];
    } else {
      // Invariant subspace found: continue from a fresh vector orthogonal to it.
      beta_[j] = 0;
      w_ = NextStartVector(n_, &start_state_);
      double unused = 0;
      const double left = Reorthogonalize(basis_, j + 1, -1, &w_, &scratch_, &unused);
      basis_.col(j + 1) = w_ / left;
    }
  }
}

Result<LanczosProcess::Ritz> LanczosProcess::RitzPairs() const {
  const Eigen::Index d = steps_;
  PM_ASSIGN_OR_RETURN(TridiagonalPairs all,
                      AllTridiagonalEigenpairs(alpha_.head(d), beta_.head(d - 1)));
  Ritz out{std::move(all.values), std::move(all.vectors), Eigen::VectorXd::Zero(d)};
  if (complete()) return out;
  if (!(beta_[d - 1] > 0)) {
    out.bound.setConstant(std::numeric_limits<double>::infinity());
    return out;
  }
  const Eigen::VectorXd next = basis_.col(d);
  const double g = (*block_ * next - sigma_ * next).norm();
  out.bound = (out.s.row(d - 1).transpose().cwiseAbs().array() / out.theta.array().abs()) *
              beta_[d - 1] * g;
  return out;
}

Eigen::MatrixXd LanczosProcess::RitzVectors(const Eigen::MatrixXd& s) const {
  Eigen::MatrixXd y(n_, s.cols());
  blas::Gemm(basis_.leftCols(s.rows()), s, y);
  return y;
}

Result<LanczosPairs> ShiftInvertLanczos(const SparseMatrix& block, int count,
                                        const LanczosSettings& settings) {
  const Eigen::Index n = block.rows();
  SparseMatrix shifted = block;
  for (Eigen::Index i = 0; i < n; ++i) shifted.coeffRef(i, i) -= settings.shift;
  auto factor = LdltSolver::Create(shifted);
  if (!factor.ok()) return NotAboveShift(settings.shift);
  return SmallestByLanczos(block, *factor, count, settings);
}

Status NotAboveShift(double sigma) {
  return InvalidArgument("matrix has an eigenvalue at or below the shift " + std::to_string(sigma) +
                         ": it must be positive semi-definite");
}

Result<LanczosPairs> SmallestByLanczos(const SparseMatrix& block, const LdltSolver& op, int count,
                                       const LanczosSettings& settings) {
  const Eigen::Index n = block.rows();
  const double sigma = settings.shift;
  const double accept = settings.tolerance * ColumnSumNorm(block);
  const Eigen::Index growth = std::max(16, count / 8);
  Eigen::Index target = settings.initial_subspace > 0
                            ? std::min<Eigen::Index>(n, settings.initial_subspace)
                            : AutoLanczosSubspace(count, static_cast<int>(n));
  LanczosProcess lanczos(&block, sigma, &op);
  for (int check = 1;; ++check) {
    lanczos.ExtendTo(target);
    const Eigen::Index d = lanczos.steps();
    // Largest theta of Op <-> smallest lambda = sigma + 1 / theta, so lambda increases.
    PM_ASSIGN_OR_RETURN(LanczosProcess::Ritz ritz, lanczos.RitzPairs());
    const auto theta = ritz.theta.tail(count).reverse();
    if (ritz.bound.tail(count).maxCoeff() <= accept) {
      LanczosPairs out;
      out.values = (1.0 / theta.array() + sigma).matrix();
      out.vectors = lanczos.RitzVectors(ritz.s.rightCols(count).rowwise().reverse());
      out.residuals = EigenResiduals(block, out.values, out.vectors);
      out.max_residual = out.residuals.maxCoeff();
      out.steps = static_cast<int>(d);
      if (out.max_residual <= accept) return out;
      if (lanczos.complete()) {
        return Internal("Lanczos for " + std::to_string(count) + " eigenpairs of a block of " +
                        std::to_string(n) + " used the whole space, yet the residual is " +
                        std::to_string(out.max_residual));
      }
    }
    if (check >= settings.max_checks) {
      return Internal("Lanczos for " + std::to_string(count) + " eigenpairs of a block of " +
                      std::to_string(n) + " did not converge in " + std::to_string(check) +
                      " iterations (" + std::to_string(d) + " steps)");
    }
    target = std::min(n, target + growth);
  }
}

}  // namespace pointmark
