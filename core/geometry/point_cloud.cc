#include "core/geometry/point_cloud.h"

namespace pointmark {

BoundingBox ComputeBoundingBox(const Eigen::MatrixX3d& points) {
  BoundingBox box;
  box.min = points.colwise().minCoeff().transpose();
  box.max = points.colwise().maxCoeff().transpose();
  return box;
}

}  // namespace pointmark
