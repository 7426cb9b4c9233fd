#include "core/patch_basis.h"

#include <Eigen/SparseCore>
#include <string>

#include "core/geometry/knn_graph.h"
#include "core/spectral/eigen_solver.h"

namespace pointmark {

Eigen::MatrixX3d Gather(const Eigen::MatrixX3d& all, const std::vector<int32_t>& idx) {
  Eigen::MatrixX3d out(static_cast<Eigen::Index>(idx.size()), 3);
  for (size_t i = 0; i < idx.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = all.row(idx[i]);
  return out;
}

int PatchEigenvectorCount(size_t points, const WatermarkParams& params) {
  return static_cast<int>(points / static_cast<size_t>(params.freq_usage));
}

// Embedding uses the rounded basis too, so Verify's stored copy is exact.
Result<PatchBasis> BasisOfPatch(const Eigen::MatrixX3d& points, const WatermarkParams& params) {
  const int a = static_cast<int>(points.rows());
  const int m = PatchEigenvectorCount(points.rows(), params);
  PM_ASSIGN_OR_RETURN(Eigen::SparseMatrix<double> laplacian,
                      BuildKnnLaplacian(points, params.neighbors));
  const int null_dim = params.skip_null_space ? CountConnectedComponents(laplacian) : 0;
  if (m + null_dim >= a) {
    return InvalidArgument("patch of " + std::to_string(a) + " points has " +
                           std::to_string(null_dim) + " graph components: cannot use " +
                           std::to_string(m) + " eigenvectors above them");
  }
  PM_ASSIGN_OR_RETURN(EigenPairs pairs, SmallestEigenpairs(laplacian, m + null_dim));
  PatchBasis basis;
  basis.null_dimension = null_dim;
  basis.eigenvalues = pairs.values.tail(m);
  basis.vectors = pairs.vectors.rightCols(m).cast<float>();
  return basis;
}

Status CheckBasisShape(const PatchBasis& basis, size_t patch, size_t points,
                       const WatermarkParams& params) {
  const int m = PatchEigenvectorCount(points, params);
  if (basis.vectors.rows() != static_cast<Eigen::Index>(points) || basis.vectors.cols() != m ||
      basis.eigenvalues.size() != m) {
    return DataLoss("basis of patch " + std::to_string(patch) + " is " +
                    std::to_string(basis.vectors.rows()) + " x " +
                    std::to_string(basis.vectors.cols()) + ", expected " + std::to_string(points) +
                    " x " + std::to_string(m));
  }
  return Status::Ok();
}

}  // namespace pointmark
