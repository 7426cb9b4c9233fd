#include "core/spectral/tridiagonal_eigen.h"

#include <Eigen/Eigenvalues>
#include <string>

#include "core/spectral/blas_lapack.h"

namespace pointmark {

Result<TridiagonalPairs> AllTridiagonalEigenpairs(const Eigen::VectorXd& diagonal,
                                                  const Eigen::VectorXd& off_diagonal) {
  const Eigen::Index d = diagonal.size();
  if (d < 1 || off_diagonal.size() + 1 != d) {
    return InvalidArgument("tridiagonal matrix of size " + std::to_string(d) + " with " +
                           std::to_string(off_diagonal.size()) + " off-diagonal entries");
  }
  auto mrrr = blas::TridiagonalEigenpairs(diagonal, off_diagonal, 0, static_cast<int>(d) - 1);
  if (mrrr.ok()) return TridiagonalPairs{std::move(mrrr->values), std::move(mrrr->vectors)};
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> qr;
  qr.computeFromTridiagonal(diagonal, off_diagonal, Eigen::ComputeEigenvectors);
  if (qr.info() != Eigen::Success) {
    return Internal("tridiagonal eigenpairs: " + mrrr.status().message() +
                    "; Eigen's QR did not converge either");
  }
  return TridiagonalPairs{qr.eigenvalues(), qr.eigenvectors()};
}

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
  PM_ASSIGN_OR_RETURN(TridiagonalPairs all, AllTridiagonalEigenpairs(diagonal, off_diagonal));
  return TridiagonalPairs{all.values.tail(count).reverse(),
                          all.vectors.rightCols(count).rowwise().reverse()};
}

}  // namespace pointmark
