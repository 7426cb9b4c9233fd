#include "core/geometry/pca.h"

#include <Eigen/Eigenvalues>

namespace pointmark {

PcaFrame ComputePcaFrame(const Eigen::MatrixX3d& points) {
  PcaFrame frame;
  const double n = static_cast<double>(points.rows());
  frame.centroid = points.colwise().mean().transpose();
  const Eigen::MatrixX3d centered = points.rowwise() - frame.centroid.transpose();
  const Eigen::Matrix3d covariance = (centered.transpose() * centered) / n;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  // Eigen sorts increasing; the frame wants decreasing.
  for (int i = 0; i < 3; ++i) {
    frame.eigenvalues(i) = solver.eigenvalues()(2 - i);
    frame.axes.col(i) = solver.eigenvectors().col(2 - i);
  }
  for (int i = 0; i < 2; ++i) {
    const Eigen::VectorXd along = centered * frame.axes.col(i);
    if (along.array().cube().sum() < 0) frame.axes.col(i) *= -1;
  }
  frame.axes.col(2) = frame.axes.col(0).cross(frame.axes.col(1));
  return frame;
}

}  // namespace pointmark
