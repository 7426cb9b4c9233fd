// The largest eigenpairs of a symmetric tridiagonal matrix: the Ritz step of
// shift-invert Lanczos (core/shift_invert_lanczos.h). Internal.
//
// LAPACK's MRRR (dstemr) computes the wanted pairs in O(d^2 + d * count), where
// the implicit QR with vectors costs O(d^3) for accumulating every rotation.
// Should LAPACK report a failure, Eigen's QR with vectors is used instead.
//
// Thread safety: no shared state.
#pragma once

#include <Eigen/Core>

#include "base/status.h"

namespace pointmark {

struct TridiagonalPairs {
  Eigen::VectorXd values;   // count largest eigenvalues, decreasing (all: increasing)
  Eigen::MatrixXd vectors;  // d x count, orthonormal
};

// Every eigenpair of T, increasing: MRRR, else Eigen's QR (the values are
// then increasing too). Same failures as below.
Result<TridiagonalPairs> AllTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                  const Eigen::VectorXd& off_diagonal);

// `diagonal` (d) and `off_diagonal` (d - 1) define T; 1 <= count <= d.
// Fails with kInvalidArgument on inconsistent sizes, with kInternal only if
// both LAPACK and Eigen's QR fail.
Result<TridiagonalPairs> LargestTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                      const Eigen::VectorXd& off_diagonal,
                                                      int count);

}  // namespace pointmark
