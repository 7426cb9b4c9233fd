// The in-memory point cloud the method works on.
//
// Units: coordinates in the file's units (the method is scale-free: strengths
// are fractions of the bounding-box diagonal). Colors, when present, are in the
// file's own scale (0..255 for uchar channels, 0..1 for float channels).
#pragma once

#include <Eigen/Core>

namespace pointmark {

struct PointCloud {
  // N x 3, one point per row.
  Eigen::MatrixX3d positions;
  // N x 3 (red, green, blue) or 0 x 3 when the cloud has no colors.
  Eigen::MatrixX3d colors;

  Eigen::Index size() const { return positions.rows(); }
  bool has_colors() const { return colors.rows() == positions.rows() && colors.rows() > 0; }
};

// Axis-aligned bounding box of `points` (N >= 1).
struct BoundingBox {
  Eigen::Vector3d min;
  Eigen::Vector3d max;
  double Diagonal() const { return (max - min).norm(); }
  double MaxExtent() const { return (max - min).maxCoeff(); }
};
BoundingBox ComputeBoundingBox(const Eigen::MatrixX3d& points);

// `count` rows at an even stride through `points`, in order (all of them when
// there are no more than `count`): a deterministic subsample.
Eigen::MatrixX3d StrideSample(const Eigen::MatrixX3d& points, Eigen::Index count);

}  // namespace pointmark
