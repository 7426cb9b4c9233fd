#include "core/spectral/blas_lapack.h"

#include <dlfcn.h>

#include <algorithm>
#include <cassert>
#include <mutex>
#include <string>
#include <vector>

namespace pointmark::blas {
namespace {

// The Fortran interface of BLAS and LAPACK: every argument by pointer, column-major.
using DgemvFn = void(const char* trans, const int* m, const int* n, const double* alpha,
                     const double* a, const int* lda, const double* x, const int* incx,
                     const double* beta, double* y, const int* incy);
using DgemmFn = void(const char* transa, const char* transb, const int* m, const int* n,
                     const int* k, const double* alpha, const double* a, const int* lda,
                     const double* b, const int* ldb, const double* beta, double* c,
                     const int* ldc);
using DstemrFn = void(const char* jobz, const char* range, const int* n, double* d, double* e,
                      const double* vl, const double* vu, const int* il, const int* iu, int* m,
                      double* w, double* z, const int* ldz, const int* nzc, int* isuppz,
                      int* tryrac, double* work, const int* lwork, int* iwork, const int* liwork,
                      int* info);

// The library is opened at the first call, not linked: the threaded OpenBLAS
// starts its thread pool when it is loaded, sized by OPENBLAS_NUM_THREADS as
// the environment says then, so a program that sets it to 1 at the top of
// main (the CLIs do) gets no pool at all, and need not start itself twice to
// make it stick (9 ms of every lab run). Without OpenBLAS, the system's
// reference BLAS and LAPACK are tried; without any, Gemv and Gemm use Eigen's
// kernels and TridiagonalEigenpairs fails (its callers fall back to Eigen).
struct Library {
  DgemvFn* dgemv = nullptr;
  DgemmFn* dgemm = nullptr;
  DstemrFn* dstemr = nullptr;
  // The threaded OpenBLAS (Debian's default, libopenblas0-pthread) is limited
  // to one thread and then runs concurrent calls correctly. The sequential
  // build (libopenblas0-serial, which update-alternatives selects when it is
  // the variant installed) does not: with two patches solved at once, the
  // bunny's Lanczos runs failed with "used the whole space, yet the residual
  // is 9.0", and with every call serialized they pass. So with that build
  // the calls take turns.
  bool sequential = false;
};

template <typename Fn>
Fn* Symbol(void* handle, const char* name) {
  return reinterpret_cast<Fn*>(dlsym(handle, name));
}

Library Open() {
  Library lib;
  void* handle = dlopen("libopenblas.so.0", RTLD_NOW | RTLD_LOCAL);
  if (handle != nullptr) {
    if (auto* threads = Symbol<void(int)>(handle, "openblas_set_num_threads")) threads(1);
    auto* parallel = Symbol<int()>(handle, "openblas_get_parallel");  // 0 = sequential build
    lib.sequential = parallel != nullptr && parallel() == 0;
  } else {
    dlopen("libblas.so.3", RTLD_NOW | RTLD_GLOBAL);  // liblapack's own dependency
    handle = dlopen("liblapack.so.3", RTLD_NOW | RTLD_LOCAL);
  }
  if (handle == nullptr) return lib;
  lib.dgemv = Symbol<DgemvFn>(handle, "dgemv_");
  lib.dgemm = Symbol<DgemmFn>(handle, "dgemm_");
  lib.dstemr = Symbol<DstemrFn>(handle, "dstemr_");
  return lib;  // the handle stays open for the life of the process
}

const Library& Lib() {
  static const Library lib = Open();
  return lib;
}

// Entered around every BLAS and LAPACK call (see Library::sequential).
class LibraryCall {
 public:
  LibraryCall() {
    if (Lib().sequential) lock_ = std::unique_lock(Mutex());
  }

 private:
  static std::mutex& Mutex() {
    static std::mutex mu;
    return mu;
  }
  std::unique_lock<std::mutex> lock_;
};

int Int(Eigen::Index value) { return static_cast<int>(value); }

}  // namespace

void Gemv(bool transpose, double alpha, Eigen::Ref<const Eigen::MatrixXd> a,
          Eigen::Ref<const Eigen::VectorXd> x, double beta, Eigen::Ref<Eigen::VectorXd> y) {
  assert(x.size() == (transpose ? a.rows() : a.cols()));
  assert(y.size() == (transpose ? a.cols() : a.rows()));
  const int m = Int(a.rows()), n = Int(a.cols()), lda = std::max(1, Int(a.outerStride()));
  if (m == 0 || n == 0) {
    y *= beta;
    return;
  }
  if (Lib().dgemv == nullptr) {
    if (beta == 0)
      y.setZero();
    else
      y *= beta;
    if (transpose) {
      y.noalias() += alpha * (a.transpose() * x);
    } else {
      y.noalias() += alpha * (a * x);
    }
    return;
  }
  const LibraryCall call;
  const int one = 1;
  Lib().dgemv(transpose ? "T" : "N", &m, &n, &alpha, a.data(), &lda, x.data(), &one, &beta,
              y.data(), &one);
}

void Gemm(Eigen::Ref<const Eigen::MatrixXd> a, Eigen::Ref<const Eigen::MatrixXd> b,
          Eigen::Ref<Eigen::MatrixXd> c) {
  assert(a.cols() == b.rows() && c.rows() == a.rows() && c.cols() == b.cols());
  const int m = Int(a.rows()), n = Int(b.cols()), k = Int(a.cols());
  if (m == 0 || n == 0) return;
  if (k == 0) {
    c.setZero();
    return;
  }
  if (Lib().dgemm == nullptr) {
    c.noalias() = a * b;
    return;
  }
  const LibraryCall call;
  const int lda = Int(a.outerStride()), ldb = Int(b.outerStride()), ldc = Int(c.outerStride());
  const double one = 1, zero = 0;
  Lib().dgemm("N", "N", &m, &n, &k, &one, a.data(), &lda, b.data(), &ldb, &zero, c.data(), &ldc);
}

Result<TridiagonalRange> TridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                               const Eigen::VectorXd& off_diagonal, int first,
                                               int last) {
  const int n = Int(diagonal.size());
  if (!(0 <= first && first <= last && last < n) || off_diagonal.size() + 1 != n) {
    return InvalidArgument("tridiagonal eigenpairs " + std::to_string(first) + ".." +
                           std::to_string(last) + " of a matrix of size " + std::to_string(n) +
                           " with " + std::to_string(off_diagonal.size()) +
                           " off-diagonal entries");
  }
  DstemrFn* const dstemr = Lib().dstemr;
  if (dstemr == nullptr) return Internal("no LAPACK found (libopenblas.so.0 or liblapack.so.3)");
  const LibraryCall call;
  // Every pair (range "A"): for a range of indices ("I"), dlarre first locates
  // the interval by bisection, which costs more than the O(d) of each extra
  // vector; and it picks dqds over bisection only when most pairs are wanted.
  // dstemr overwrites d and e, and wants e to have n entries (the last is workspace).
  Eigen::VectorXd d = diagonal, e(n);
  e.head(n - 1) = off_diagonal;
  e[n - 1] = 0;
  Eigen::VectorXd values(n);
  Eigen::MatrixXd vectors(n, n);
  std::vector<int> support(2 * static_cast<size_t>(n));
  const double no_bound = 0;
  const int no_index = 0;
  int found = 0, tryrac = 1, info = 0;
  // Workspace query first (lwork = liwork = -1).
  double work_size = 0;
  int iwork_size = 0, query = -1;
  dstemr("V", "A", &n, d.data(), e.data(), &no_bound, &no_bound, &no_index, &no_index, &found,
         values.data(), vectors.data(), &n, &n, support.data(), &tryrac, &work_size, &query,
         &iwork_size, &query, &info);
  if (info == 0) {
    const int lwork = static_cast<int>(work_size), liwork = iwork_size;
    std::vector<double> work(std::max(1, lwork));
    std::vector<int> iwork(std::max(1, liwork));
    dstemr("V", "A", &n, d.data(), e.data(), &no_bound, &no_bound, &no_index, &no_index, &found,
           values.data(), vectors.data(), &n, &n, support.data(), &tryrac, work.data(), &lwork,
           iwork.data(), &liwork, &info);
  }
  if (info != 0 || found != n) {
    return Internal("LAPACK dstemr failed (info " + std::to_string(info) + ", found " +
                    std::to_string(found) + " of " + std::to_string(n) +
                    " pairs) on a tridiagonal matrix of size " + std::to_string(n));
  }
  const int wanted = last - first + 1;
  return TridiagonalRange{values.segment(first, wanted), vectors.middleCols(first, wanted)};
}

}  // namespace pointmark::blas
