#include "core/spectral/shift_invert_lanczos.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "core/spectral/blas_lapack.h"
#include "core/spectral/ldlt_solver.h"
#include "core/spectral/tridiagonal_eigen.h"

namespace pointmark {
namespace {

using SparseMatrix = Eigen::SparseMatrix<double>;

// Deterministic start (and restart) vectors, uniform in [-0.5, 0.5): splitmix64
// is fully specified, so the basis does not depend on the standard library.
class StartVectors {
 public:
  Eigen::VectorXd Next(Eigen::Index n) {
    Eigen::VectorXd v(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      state_ += 0x9E3779B97F4A7C15ull;
      uint64_t z = state_;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      z ^= z >> 31;
      v[i] = static_cast<double>(z >> 11) * 0x1.0p-53 - 0.5;
    }
    return v;
  }

 private:
  uint64_t state_ = 0x5eed;
};

double ColumnSumNorm(const SparseMatrix& m) {
  double norm = 0;
  for (Eigen::Index col = 0; col < m.outerSize(); ++col) {
    double sum = 0;
    for (SparseMatrix::InnerIterator it(m, col); it; ++it) sum += std::abs(it.value());
    norm = std::max(norm, sum);
  }
  return norm;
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

Result<LanczosPairs> ShiftInvertLanczos(const SparseMatrix& block, int count,
                                        const LanczosSettings& settings) {
  const Eigen::Index n = block.rows();
  const double sigma = settings.shift;

  SparseMatrix shifted = block;
  for (Eigen::Index i = 0; i < n; ++i) shifted.coeffRef(i, i) -= sigma;
  auto factor = LdltSolver::Create(shifted);
  if (!factor.ok()) {
    return InvalidArgument("matrix has an eigenvalue at or below the shift " +
                           std::to_string(sigma) + ": it must be positive semi-definite");
  }

  const double norm = ColumnSumNorm(block);
  const double accept = settings.tolerance * norm;
  const Eigen::Index growth = std::max(16, count / 8);
  Eigen::Index target = settings.initial_subspace > 0
                            ? std::min<Eigen::Index>(n, settings.initial_subspace)
                            : AutoLanczosSubspace(count, static_cast<int>(n));

  StartVectors start;
  // Room for a few extensions up front: growing the basis copies all of it.
  Eigen::MatrixXd basis(n, std::min(n, target + 1 + 4 * growth));
  basis.col(0) = start.Next(n).normalized();
  Eigen::VectorXd alpha(basis.cols()), beta(basis.cols());
  Eigen::VectorXd w(n), scratch(basis.cols());
  double t_norm = 0;  // running estimate of ||T|| for the breakdown test
  Eigen::Index steps = 0;

  for (int check = 1;; ++check) {
    if (basis.cols() < std::min(n, target + 1)) {
      const Eigen::Index cols = std::min(n, target + 1 + 4 * growth);
      basis.conservativeResize(Eigen::NoChange, cols);
      alpha.conservativeResize(cols);
      beta.conservativeResize(cols);
      scratch.resize(cols);
    }
    while (steps < target) {
      const Eigen::Index j = steps;
      factor->Solve(basis.col(j), w);
      if (j > 0) w -= beta[j - 1] * basis.col(j - 1);
      alpha[j] = basis.col(j).dot(w);
      w -= alpha[j] * basis.col(j);
      beta[j] = Reorthogonalize(basis, j + 1, j, &w, &scratch, &alpha[j]);
      t_norm = std::max({t_norm, std::abs(alpha[j]), beta[j]});
      ++steps;
      if (steps == n) break;  // the basis spans everything; there is no next vector
      if (beta[j] > t_norm * std::numeric_limits<double>::epsilon() * std::sqrt(double(n))) {
        basis.col(j + 1) = w / beta[j];
      } else {
        // Invariant subspace found: continue from a fresh vector orthogonal to it.
        beta[j] = 0;
        w = start.Next(n);
        double unused = 0;
        const double left = Reorthogonalize(basis, j + 1, -1, &w, &scratch, &unused);
        basis.col(j + 1) = w / left;
      }
    }
    const Eigen::Index d = steps;
    const bool complete = d == n;

    // Largest theta of Op <-> smallest lambda = sigma + 1 / theta, so lambda increases.
    PM_ASSIGN_OR_RETURN(TridiagonalPairs ritz,
                        LargestTridiagonalEigenpairs(alpha.head(d), beta.head(d - 1), count));
    const Eigen::MatrixXd& s = ritz.vectors;
    const Eigen::VectorXd& theta = ritz.values;

    // Right after a breakdown the pairs are exact but only for the invariant
    // subspace found so far: never stop there.
    bool estimated = complete;
    if (!complete && beta[d - 1] > 0) {
      // ||B y - lambda y|| = beta_d |s_d| ||(B - sigma I) v_{d+1}|| / theta, exactly in exact
      // arithmetic.
      const double g = (shifted * basis.col(d)).norm();
      const double worst =
          (s.row(d - 1).transpose().cwiseAbs().array() / theta.array()).maxCoeff() * beta[d - 1] *
          g;
      estimated = worst <= accept;
    }
    if (estimated) {
      LanczosPairs out;
      out.values = (1.0 / theta.array() + sigma).matrix();
      out.vectors.resize(n, count);
      blas::Gemm(basis.leftCols(d), s, out.vectors);
      out.residuals = EigenResiduals(block, out.values, out.vectors);
      out.max_residual = out.residuals.maxCoeff();
      out.steps = static_cast<int>(steps);
      if (out.max_residual <= accept) return out;
      if (complete) {
        return Internal("Lanczos for " + std::to_string(count) + " eigenpairs of a block of " +
                        std::to_string(n) + " used the whole space, yet the residual is " +
                        std::to_string(out.max_residual));
      }
    }
    if (check >= settings.max_checks) {
      return Internal("Lanczos for " + std::to_string(count) + " eigenpairs of a block of " +
                      std::to_string(n) + " did not converge in " + std::to_string(check) +
                      " iterations (" + std::to_string(steps) + " steps)");
    }
    target = std::min(n, target + growth);
  }
}

}  // namespace pointmark
