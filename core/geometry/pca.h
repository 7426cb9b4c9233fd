// Principal component analysis of a point set.
//
// Used twice: the object's frame feeds the watermark hash (docs/method.md embedding step 5:
// f_e = eigenvalues, f_v = eigenvectors) and PCA registration (extraction 1).
#pragma once

#include <Eigen/Core>

namespace pointmark {

struct PcaFrame {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  // Eigenvalues of the covariance (divided by N), decreasing.
  Eigen::Vector3d eigenvalues = Eigen::Vector3d::Zero();
  // Unit eigenvectors as columns, in the order of `eigenvalues`, forming a
  // right-handed frame. Canonical signs: the first two axes point so that the
  // third central moment (skew) of the points along them is non-negative; the
  // third is their cross product. The sign rule is a convention, not robust on
  // symmetric objects: registration tries every sign candidate.
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
};

// `points` must have at least one row.
PcaFrame ComputePcaFrame(const Eigen::MatrixX3d& points);

}  // namespace pointmark
