// A 3D affine map x -> A x + t, and its least-squares fit to point pairs
// (docs/method.md extraction step 1: the paper's tool for user-given
// correspondences, each row of the 3x4 matrix [A | t] by linear least squares).
#pragma once

#include <Eigen/Core>

#include "base/status.h"

namespace pointmark {

struct AffineTransform {
  Eigen::Matrix3d linear = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  // Applies the map to every row.
  Eigen::MatrixX3d Apply(const Eigen::MatrixX3d& points) const;
  Eigen::Vector3d Apply(const Eigen::Vector3d& point) const;
  // (this * other)(x) = this(other(x)).
  AffineTransform Compose(const AffineTransform& other) const;
  // Cube root of |det(linear)|: the uniform scale of a similarity.
  double Scale() const;
};

// The affine map minimising sum_i |A from_i + t - to_i|^2 (rows are pairs).
// Needs >= 4 pairs whose `from` points span 3D: fails with kInvalidArgument
// ("points are coplanar ...") when the smallest spread of the centred
// `from` points is below 1e-6 of the largest, or when the fitted linear part
// is singular (the `to` points are degenerate).
Result<AffineTransform> FitAffineLeastSquares(const Eigen::MatrixX3d& from,
                                              const Eigen::MatrixX3d& to);

// The similarity (rotation, uniform scale, translation) minimising sum_i |s R
// from_i + t - to_i|^2 over matching columns (Umeyama 1991). Needs >= 3
// non-collinear columns for a unique answer; degenerate input gives a
// degenerate map, which callers reject by its scale or its residual.
AffineTransform FitSimilarity(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to);

}  // namespace pointmark
