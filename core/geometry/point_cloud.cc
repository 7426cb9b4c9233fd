#include "core/geometry/point_cloud.h"

namespace pointmark {

BoundingBox ComputeBoundingBox(const Eigen::MatrixX3d& points) {
  BoundingBox box;
  box.min = points.colwise().minCoeff().transpose();
  box.max = points.colwise().maxCoeff().transpose();
  return box;
}

Eigen::MatrixX3d StrideSample(const Eigen::MatrixX3d& points, Eigen::Index count) {
  const Eigen::Index n = points.rows();
  if (n <= count) return points;
  Eigen::MatrixX3d out(count, 3);
  for (Eigen::Index i = 0; i < count; ++i) out.row(i) = points.row(i * n / count);
  return out;
}

}  // namespace pointmark
