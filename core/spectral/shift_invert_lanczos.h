// Shift-invert Lanczos for the smallest eigenpairs of one connected,
// symmetric block whose eigenvalues all exceed the shift. Internal to
// SmallestEigenpairs (core/eigen_solver.h), which splits a matrix into such
// blocks; use that instead.
//
// Method: Lanczos on Op = (B - sigma I)^-1, factored once by a sparse LDL^T
// with AMD ordering, with full reorthogonalization of each new basis vector
// (one classical Gram-Schmidt pass, a second when the first removed more than
// 1 - 1/sqrt(2) of its norm). No restarts: the basis grows until the wanted
// Ritz pairs converge, which for Laplacian spectra costs fewer operator
// applications and less orthogonalization than implicit restarts
// (docs/performance.md). LanczosProcess is the process itself, for any
// sigma (Op may be indefinite); spectrum slicing (core/spectrum_slicing.h)
// runs one per slice.
//
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <limits>

#include "base/status.h"
#include "core/spectral/ldlt_solver.h"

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

// The Lanczos process on Op = (B - sigma I)^-1 from a fixed start vector.
// Op's solver and B must outlive it.
class LanczosProcess {
 public:
  LanczosProcess(const Eigen::SparseMatrix<double>* block, double sigma, const LdltSolver* op);

  // Runs steps until steps() == min(target, size) (no-op when already there).
  void ExtendTo(Eigen::Index target);
  Eigen::Index steps() const { return steps_; }
  // The basis spans the whole space: the Ritz pairs are exact.
  bool complete() const { return steps_ == n_; }

  struct Ritz {
    Eigen::VectorXd theta;  // every eigenvalue of T, increasing; lambda = sigma + 1 / theta
    Eigen::MatrixXd s;      // steps x steps, their eigenvectors
    // Per pair, ||B y - lambda y|| for y = V s_i, exactly in exact arithmetic:
    // beta_d |s_{d,i}| ||(B - sigma I) v_{d+1}|| / |theta_i|. 0 when complete;
    // +inf right after a breakdown (the pairs are then exact, but only for
    // the invariant subspace found so far).
    Eigen::VectorXd bound;
  };
  Result<Ritz> RitzPairs() const;
  // V s for the chosen columns of Ritz::s (size x s.cols()).
  Eigen::MatrixXd RitzVectors(const Eigen::MatrixXd& s) const;

 private:
  const Eigen::SparseMatrix<double>* block_;
  double sigma_;
  const LdltSolver* op_;
  Eigen::Index n_;
  Eigen::MatrixXd basis_;
  Eigen::VectorXd alpha_, beta_, w_, scratch_;
  double t_norm_ = 0;  // running estimate of ||T|| for the breakdown test
  Eigen::Index steps_ = 0;
  uint64_t start_state_ = 0x5eed;
};

// The `count` smallest eigenpairs of the symmetric matrix `block`
// (1 <= count < size). Fails with kInvalidArgument if B - sigma I is not
// positive definite, kInternal on non-convergence within max_checks.
Result<LanczosPairs> ShiftInvertLanczos(const Eigen::SparseMatrix<double>& block, int count,
                                        const LanczosSettings& settings);

// The same with `op` = (B - settings.shift I)^-1 already factored (positive
// definite).
Result<LanczosPairs> SmallestByLanczos(const Eigen::SparseMatrix<double>& block,
                                       const LdltSolver& op, int count,
                                       const LanczosSettings& settings);

// The kInvalidArgument of a matrix with an eigenvalue at or below sigma.
Status NotAboveShift(double sigma);

}  // namespace pointmark
