// Shift-invert Lanczos for the smallest eigenpairs of one connected,
// symmetric block whose eigenvalues all exceed the shift. Internal to
// SmallestEigenpairs (core/eigen_solver.h), which splits a matrix into such
// blocks; use that instead.
//
// Method: Lanczos on Op = (B - sigma I)^-1, factored once by a sparse LDL^T
// with AMD ordering (SPD since every eigenvalue of B exceeds sigma), with full
// reorthogonalization of each new basis vector (one classical Gram-Schmidt
// pass, a second when the first removed more than 1 - 1/sqrt(2) of its norm).
// No restarts: the basis grows until the wanted Ritz pairs converge, which for
// Laplacian spectra costs fewer operator applications and less
// orthogonalization than implicit restarts (docs/performance.md).
//
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "base/status.h"

namespace pointmark {

struct LanczosSettings {
  double shift = -1e-2;      // sigma < 0
  double tolerance = 1e-10;  // true residual <= tolerance * ||B||_1
  int max_checks = 1000;     // convergence checks before giving up
  int initial_subspace = 0;  // basis size at the first check; 0 = auto
};

struct LanczosPairs {
  Eigen::VectorXd values;     // count, increasing
  Eigen::MatrixXd vectors;    // size x count, orthonormal
  Eigen::VectorXd residuals;  // ||B v_j - lambda_j v_j|| per pair
  double max_residual = 0;    // max of residuals
  int steps = 0;              // operator applications
};

// ||matrix v_j - values_j v_j|| for every column v_j of `vectors`, without an
// n x count temporary.
Eigen::VectorXd EigenResiduals(const Eigen::SparseMatrix<double>& matrix,
                               const Eigen::VectorXd& values, const Eigen::MatrixXd& vectors);

// Basis size at the first convergence check when `settings` says auto:
// ceil(1.85 * count) + 30, capped at `size`.
int AutoLanczosSubspace(int count, int size);

// The `count` smallest eigenpairs of the symmetric matrix `block`
// (1 <= count < size). Fails with kInvalidArgument if B - sigma I is not
// positive definite, kInternal on non-convergence within max_checks.
Result<LanczosPairs> ShiftInvertLanczos(const Eigen::SparseMatrix<double>& block, int count,
                                        const LanczosSettings& settings);

}  // namespace pointmark
