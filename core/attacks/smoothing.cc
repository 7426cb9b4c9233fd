// Low-pass filtering attacks: Laplacian and Taubin (lambda|mu) smoothing over
// the symmetric kNN graph with uniform weights.
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"
#include "core/geometry/knn_graph.h"

namespace pointmark {

using attack_internal::CheckCloud;

namespace {

constexpr int kMaxIterations = 10000;

// The umbrella operator U(P) = mean of neighbours - P = -D^-1 L P, with the
// graph fixed at the input's neighbourhoods.
class Umbrella {
 public:
  static Result<Umbrella> Build(const Eigen::MatrixX3d& points, int k) {
    if (points.rows() < k + 1) {
      return InvalidArgument("the cloud has " + std::to_string(points.rows()) +
                             " points, smoothing with neighbors = " + std::to_string(k) +
                             " needs at least " + std::to_string(k + 1));
    }
    PM_ASSIGN_OR_RETURN(Eigen::SparseMatrix<double> laplacian, BuildKnnLaplacian(points, k));
    Eigen::VectorXd inverse_degree = laplacian.diagonal().cwiseInverse();  // degree >= k >= 1
    return Umbrella(std::move(laplacian), std::move(inverse_degree));
  }

  // P += factor * U(P), all points at once.
  void Step(double factor, Eigen::MatrixX3d* points) const {
    const Eigen::MatrixX3d lp = laplacian_ * (*points);
    *points -= factor * (inverse_degree_.asDiagonal() * lp);
  }

 private:
  Umbrella(Eigen::SparseMatrix<double> laplacian, Eigen::VectorXd inverse_degree)
      : laplacian_(std::move(laplacian)), inverse_degree_(std::move(inverse_degree)) {}
  Eigen::SparseMatrix<double> laplacian_;
  Eigen::VectorXd inverse_degree_;
};

Status CheckCommon(int iterations, double lambda, int neighbors) {
  if (iterations < 0 || iterations > kMaxIterations) {
    return InvalidArgument("iterations must be in [0, " + std::to_string(kMaxIterations) +
                           "], got " + std::to_string(iterations));
  }
  if (!(lambda > 0 && lambda <= 1)) {
    return InvalidArgument("lambda must be in (0, 1], got " + FormatNumber(lambda));
  }
  if (neighbors < kMinGraphNeighbors || neighbors > kMaxGraphNeighbors) {
    return InvalidArgument("neighbors must be in [" + std::to_string(kMinGraphNeighbors) + ", " +
                           std::to_string(kMaxGraphNeighbors) + "], got " +
                           std::to_string(neighbors));
  }
  return Status::Ok();
}

// Runs `iterations` rounds of the given step factors.
Result<PointCloud> Smooth(const PointCloud& cloud, int iterations, int neighbors,
                          const std::vector<double>& factors, const Progress& progress) {
  PM_ASSIGN_OR_RETURN(const Umbrella umbrella, Umbrella::Build(cloud.positions, neighbors));
  PointCloud out = cloud;
  for (int it = 0; it < iterations; ++it) {
    if (progress.Cancelled()) return Cancelled("smoothing cancelled");
    for (double factor : factors) umbrella.Step(factor, &out.positions);
    progress.Report("smoothing", static_cast<double>(it + 1) / iterations);
  }
  return out;
}

}  // namespace

Result<PointCloud> SmoothLaplacian(const PointCloud& cloud,
                                   const LaplacianSmoothingOptions& options,
                                   const Progress& progress) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  PM_RETURN_IF_ERROR(CheckCommon(options.iterations, options.lambda, options.neighbors));
  return Smooth(cloud, options.iterations, options.neighbors, {options.lambda}, progress);
}

Result<PointCloud> SmoothTaubin(const PointCloud& cloud, const TaubinSmoothingOptions& options,
                                const Progress& progress) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  PM_RETURN_IF_ERROR(CheckCommon(options.iterations, options.lambda, options.neighbors));
  if (!(options.mu >= -1 && options.mu < -options.lambda)) {
    return InvalidArgument("mu must be in [-1, -lambda) = [-1, " + FormatNumber(-options.lambda) +
                           "), got " + FormatNumber(options.mu));
  }
  return Smooth(cloud, options.iterations, options.neighbors, {options.lambda, options.mu},
                progress);
}

}  // namespace pointmark
