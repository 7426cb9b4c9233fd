#include "core/spectral/blas_lapack.h"

#include <algorithm>
#include <cassert>
#include <mutex>
#include <string>
#include <vector>

// The Fortran interface of BLAS and LAPACK: every argument by pointer, column-major.
extern "C" {
void dgemv_(const char* trans, const int* m, const int* n, const double* alpha, const double* a,
            const int* lda, const double* x, const int* incx, const double* beta, double* y,
            const int* incy);
void dgemm_(const char* transa, const char* transb, const int* m, const int* n, const int* k,
            const double* alpha, const double* a, const int* lda, const double* b, const int* ldb,
            const double* beta, double* c, const int* ldc);
void dstemr_(const char* jobz, const char* range, const int* n, double* d, double* e,
             const double* vl, const double* vu, const int* il, const int* iu, int* m, double* w,
             double* z, const int* ldz, const int* nzc, int* isuppz, int* tryrac, double* work,
             const int* lwork, int* iwork, const int* liwork, int* info);
// OpenBLAS only; weak, so another BLAS links too (they then simply are not called).
void openblas_set_num_threads(int threads) __attribute__((weak));
int openblas_get_parallel() __attribute__((weak));  // 0 = the sequential build
}

namespace pointmark::blas {
namespace {

// Entered around every BLAS and LAPACK call. The threaded OpenBLAS (Debian's
// default, libopenblas0-pthread) is limited to one thread here and then runs
// concurrent calls correctly. The sequential build (libopenblas0-serial, which
// update-alternatives selects when it is the variant installed) does not:
// with two patches solved at once, the bunny's Lanczos runs failed with "used
// the whole space, yet the residual is 9.0", and with every call serialized
// they pass. So with that build the calls take turns.
class LibraryCall {
 public:
  LibraryCall() {
    static const bool sequential = [] {
      if (openblas_set_num_threads != nullptr) openblas_set_num_threads(1);
      return openblas_get_parallel != nullptr && openblas_get_parallel() == 0;
    }();
    if (sequential) lock_ = std::unique_lock(Mutex());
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
  const LibraryCall call;
  const int one = 1;
  dgemv_(transpose ? "T" : "N", &m, &n, &alpha, a.data(), &lda, x.data(), &one, &beta, y.data(),
         &one);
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
  const LibraryCall call;
  const int lda = Int(a.outerStride()), ldb = Int(b.outerStride()), ldc = Int(c.outerStride());
  const double one = 1, zero = 0;
  dgemm_("N", "N", &m, &n, &k, &one, a.data(), &lda, b.data(), &ldb, &zero, c.data(), &ldc);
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
  dstemr_("V", "A", &n, d.data(), e.data(), &no_bound, &no_bound, &no_index, &no_index, &found,
          values.data(), vectors.data(), &n, &n, support.data(), &tryrac, &work_size, &query,
          &iwork_size, &query, &info);
  if (info == 0) {
    const int lwork = static_cast<int>(work_size), liwork = iwork_size;
    std::vector<double> work(std::max(1, lwork));
    std::vector<int> iwork(std::max(1, liwork));
    dstemr_("V", "A", &n, d.data(), e.data(), &no_bound, &no_bound, &no_index, &no_index, &found,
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
