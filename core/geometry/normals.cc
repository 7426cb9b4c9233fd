#include "core/geometry/normals.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <string>
#include <vector>

namespace pointmark {

Eigen::Vector3d PcaNormal(const KdTree& tree, const std::vector<Neighbor>& neighbors) {
  const Eigen::MatrixX3d& points = tree.points();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Neighbor& n : neighbors) mean += points.row(n.index).transpose();
  mean /= static_cast<double>(std::max<size_t>(neighbors.size(), 1));
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Neighbor& n : neighbors) {
    const Eigen::Vector3d d = points.row(n.index).transpose() - mean;
    covariance += d * d.transpose();
  }
  if (!(covariance.trace() > 0)) return Eigen::Vector3d::UnitZ();
  // The iterative solver: computeDirect loses accuracy on nearly flat
  // neighbourhoods, exactly where normals matter most.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  Eigen::Vector3d normal = solver.eigenvectors().col(0).normalized();
  Eigen::Index axis = 0;
  normal.cwiseAbs().maxCoeff(&axis);
  if (normal(axis) < 0) normal = -normal;
  return normal;
}

Result<Eigen::MatrixX3d> EstimateNormals(const KdTree& tree, int k) {
  if (k < 3) return InvalidArgument("normal estimation needs k >= 3, got " + std::to_string(k));
  if (tree.size() < 3) {
    return InvalidArgument("normal estimation needs at least 3 points, got " +
                           std::to_string(tree.size()));
  }
  Eigen::MatrixX3d normals(tree.size(), 3);
  std::vector<Neighbor> neighbors;
  for (Eigen::Index i = 0; i < tree.size(); ++i) {
    tree.Knn(tree.points().row(i).transpose(), k, &neighbors);
    normals.row(i) = PcaNormal(tree, neighbors).transpose();
  }
  return normals;
}

}  // namespace pointmark
