// The largest eigenpairs of a symmetric tridiagonal matrix: the Ritz step of
// shift-invert Lanczos (core/shift_invert_lanczos.h). Internal.
//
// Eigenvalues come from Eigen's implicit QR without vectors (O(d^2)); the
// eigenvectors of the wanted ones from inverse iteration, orthogonalized
// against their cluster (consecutive eigenvalues closer than 1e-3 ||T||), as
// LAPACK's dstein does: O(d * count * cluster) instead of the O(d^3) of
// accumulating every rotation. The result is verified (residual and
// orthonormality to 1e-12 relative); when that fails, the full QR with vectors
// is used instead, so the output is always as accurate as the full QR's.
//
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>

#include "core/status.h"

namespace pointmark {

struct TridiagonalPairs {
  Eigen::VectorXd values;   // count largest eigenvalues, decreasing
  Eigen::MatrixXd vectors;  // d x count, orthonormal
};

// `diagonal` (d) and `off_diagonal` (d - 1) define T; 1 <= count <= d.
// Fails with kInternal only if Eigen's QR does not converge.
Result<TridiagonalPairs> LargestTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                      const Eigen::VectorXd& off_diagonal,
                                                      int count);

}  // namespace pointmark
