// The few dense kernels of the eigen solver, on the system's BLAS and LAPACK
// (Debian's OpenBLAS, which selects AVX2 or AVX-512 code at run time; Eigen's
// own kernels are compiled for the x86-64 baseline). Internal to
// core/shift_invert_lanczos.cc and core/tridiagonal_eigen.cc.
//
// The library is opened at the first call (dlopen of libopenblas.so.0, else
// the reference liblapack.so.3), not linked, so that a program can set
// OPENBLAS_NUM_THREADS=1 at the top of main, before OpenBLAS would start a
// thread pool it never uses. Without either, Gemv and Gemm run on Eigen and
// TridiagonalEigenpairs returns kInternal.
//
// Thread safety: every function may be called concurrently. They run on the
// calling thread only: the first call limits OpenBLAS to one thread, because
// pointmark already runs patches in parallel (core/parallel.h) and nested
// BLAS threads would oversubscribe the cores. On OpenBLAS's sequential build,
// which is not safe for concurrent calls, they take turns behind one mutex.
#pragma once

#include <Eigen/Core>

#include "base/status.h"

namespace pointmark::blas {

// y = alpha * op(a) * x + beta * y, op(a) = a or a^T (dgemv).
// Preconditions: sizes agree (checked with assertions only).
void Gemv(bool transpose, double alpha, Eigen::Ref<const Eigen::MatrixXd> a,
          Eigen::Ref<const Eigen::VectorXd> x, double beta, Eigen::Ref<Eigen::VectorXd> y);

// c = a * b (dgemm); c must already have a.rows() x b.cols().
void Gemm(Eigen::Ref<const Eigen::MatrixXd> a, Eigen::Ref<const Eigen::MatrixXd> b,
          Eigen::Ref<Eigen::MatrixXd> c);

// Eigenpairs `first`..`last` (0-based, in increasing order of eigenvalue) of
// the symmetric tridiagonal matrix with `diagonal` (d) and `off_diagonal`
// (d - 1), by LAPACK's MRRR (dstemr): all d pairs are computed, O(d^2) in
// all, orthogonal to working precision. Fails with kInvalidArgument unless
// 0 <= first <= last < d and the sizes agree; with kInternal when LAPACK
// reports an error.
struct TridiagonalRange {
  Eigen::VectorXd values;   // count, increasing
  Eigen::MatrixXd vectors;  // d x count, orthonormal
};
Result<TridiagonalRange> TridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                               const Eigen::VectorXd& off_diagonal, int first,
                                               int last);

}  // namespace pointmark::blas
