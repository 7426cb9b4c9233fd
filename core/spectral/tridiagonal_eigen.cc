#include "core/spectral/tridiagonal_eigen.h"

#include <Eigen/Eigenvalues>
#include <string>

#include "core/spectral/blas_lapack.h"

namespace pointmark {

Result<TridiagonalPairs> LargestTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                      const Eigen::VectorXd& off_diagonal,
                                                      int count) {
  const Eigen::Index d = diagonal.size();
  if (count < 1 || count > d || off_diagonal.size() + 1 != d) {
    return InvalidArgument("tridiagonal matrix of size " + std::to_string(d) + " with " +
                           std::to_string(off_diagonal.size()) +
                           " off-diagonal entries: cannot take its " + std::to_string(count) +
                           " largest eigenpairs");
  }
  TridiagonalPairs out;
  auto mrrr = blas::TridiagonalEigenpairs(diagonal, off_diagonal, static_cast<int>(d) - count,
                                          static_cast<int>(d) - 1);
  if (mrrr.ok()) {
    out.values = mrrr->values.reverse();
    out.vectors = mrrr->vectors.rowwise().reverse();
    return out;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> qr;
  qr.computeFromTridiagonal(diagonal, off_diagonal, Eigen::ComputeEigenvectors);
  if (qr.info() != Eigen::Success) {
    return Internal("tridiagonal eigenpairs: " + mrrr.status().message() +
                    "; Eigen's QR did not converge either");
  }
  out.values = qr.eigenvalues().tail(count).reverse();
  out.vectors = qr.eigenvectors().rightCols(count).rowwise().reverse();
  return out;
}

}  // namespace pointmark
