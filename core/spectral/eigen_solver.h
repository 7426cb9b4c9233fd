// The smallest eigenpairs of a patch Laplacian (docs/method.md embedding step 3).
//
// Exact solver: every returned pair is converged to the requested tolerance,
// measured as the true residual ||L v - lambda v||, or the call fails. The
// matrix is split into its connected blocks (a disconnected kNN graph has one
// zero eigenvalue per component, and a Krylov method started from one vector
// cannot see more than one copy of a repeated eigenvalue); each block is solved
// by shift-invert Lanczos with full reorthogonalization, in slices of the
// wanted spectrum certified by inertia (core/spectral/spectrum_slicing.h), or
// densely when small.
//
// Thread safety: SmallestEigenpairs has no shared state; concurrent calls are
// safe. It is single-threaded.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include "base/status.h"

namespace pointmark {

struct EigenSolverOptions {
  // Shift sigma of shift-invert, must be < 0: the Laplacian is singular, so
  // sigma = 0 fails to factor (or silently returns wrong pairs in solvers that
  // do not check). Any value in [-1e-1, -1e-3] gives the same pairs and speed.
  // Default: -1e-2.
  double shift = -1e-2;
  // Relative tolerance: every pair satisfies ||L v - lambda v|| <=
  // tolerance * ||L||_1 (||L||_1 = largest absolute column sum, 2 * max degree
  // for a graph Laplacian). Must be in (0, 1). Default: 1e-10.
  double tolerance = 1e-10;
  // Convergence checks allowed per connected block; each check that fails
  // extends the Krylov basis by max(16, count/8) vectors. Default: 1000 (the
  // basis reaches the block size, and so exactness, long before).
  int max_iterations = 1000;
  // Krylov basis size at the first convergence check of a block that needs
  // `count` pairs; 0 = auto: ceil(1.85 * count) + 30, about the size at which
  // smooth-surface and bunny patches converge (docs/performance.md, "Eigen
  // solver"). Otherwise must exceed count. Capped at the block size.
  // Default: 0.
  int subspace = 0;
  // Blocks with fewer points use a dense symmetric eigensolver (all pairs),
  // as do blocks whose Krylov basis would reach the block size anyway. For
  // count = size / 10, Lanczos is already 2x faster at 50 points and 4x at 100
  // (docs/performance.md, "Eigen solver"). Default: 40.
  int dense_below = 40;
  // Spectrum slicing (core/spectrum_slicing.h): Lanczos runs per block, each
  // for a slice of the wanted pairs, with every slice boundary certified by
  // inertia. 1 = one plain run; 0 = auto: count / 72, clamped to [1, 4]
  // (docs/performance.md, "Spectrum slicing"). Default: 0.
  int slices = 0;
};

struct EigenPairs {
  // `count` eigenvalues, increasing (repeated ones appear repeatedly).
  Eigen::VectorXd values;
  // a x count, orthonormal columns; column j belongs to values[j]. Each is
  // sign-canonical: its entry of largest |value| is positive (ties: lowest index).
  Eigen::MatrixXd vectors;
  // max_j ||L v_j - lambda_j v_j||, measured on the input matrix.
  double max_residual = 0;
  // Lanczos steps (applications of (L - sigma I)^-1) over all blocks; 0 when
  // every block was solved densely.
  int iterations = 0;
  // Lanczos runs over all blocks (one per slice).
  int runs = 0;
  // Every block's pairs are certified by inertia to be its smallest
  // (spectrum slicing, or a dense solve).
  bool certified = true;
};

// The `count` smallest eigenpairs of the symmetric positive semi-definite
// a x a matrix `laplacian` (only the structure of a Laplacian is assumed:
// symmetric, every eigenvalue > options.shift). Deterministic: a fixed start
// vector per block, so the same input gives bit-identical output.
//
// Fails with kInvalidArgument when count < 1 or count >= a, the matrix is not
// square, not symmetric, has non-finite entries or an eigenvalue <= shift, or
// an option is out of range; with kInternal (naming count, size and
// iterations) when a block does not converge within max_iterations.
Result<EigenPairs> SmallestEigenpairs(const Eigen::SparseMatrix<double>& laplacian, int count,
                                      const EigenSolverOptions& options = {});

}  // namespace pointmark
