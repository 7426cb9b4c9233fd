#include "core/geometry/affine_transform.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <cmath>
#include <string>

namespace pointmark {
namespace {

// Below this ratio of smallest to largest spread the points span a plane
// (or less) and a 3D linear map is not determined by them.
constexpr double kMinSpreadRatio = 1e-6;

}  // namespace

Eigen::MatrixX3d AffineTransform::Apply(const Eigen::MatrixX3d& points) const {
  Eigen::MatrixX3d out = points * linear.transpose();
  out.rowwise() += translation.transpose();
  return out;
}

Eigen::Vector3d AffineTransform::Apply(const Eigen::Vector3d& point) const {
  return linear * point + translation;
}

AffineTransform AffineTransform::Compose(const AffineTransform& other) const {
  AffineTransform out;
  out.linear = linear * other.linear;
  out.translation = linear * other.translation + translation;
  return out;
}

double AffineTransform::Scale() const { return std::cbrt(std::abs(linear.determinant())); }

Result<AffineTransform> FitAffineLeastSquares(const Eigen::MatrixX3d& from,
                                              const Eigen::MatrixX3d& to) {
  if (from.rows() != to.rows()) {
    return InvalidArgument("affine fit needs as many target points as source points, got " +
                           std::to_string(from.rows()) + " and " + std::to_string(to.rows()));
  }
  if (from.rows() < 4) {
    return InvalidArgument("affine fit needs at least 4 point pairs, got " +
                           std::to_string(from.rows()));
  }
  const Eigen::RowVector3d from_mean = from.colwise().mean();
  const Eigen::RowVector3d to_mean = to.colwise().mean();
  const Eigen::MatrixX3d f = from.rowwise() - from_mean;
  const Eigen::MatrixX3d g = to.rowwise() - to_mean;
  // Spread of the source points along their principal directions.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> spread(f.transpose() * f);
  const Eigen::Vector3d sigma = spread.eigenvalues().cwiseMax(0).cwiseSqrt();
  if (!(sigma(2) > 0) || sigma(0) < kMinSpreadRatio * sigma(2)) {
    return InvalidArgument("affine fit: the " + std::to_string(from.rows()) +
                           " source points are coplanar or collinear (spread ratio " +
                           std::to_string(sigma(2) > 0 ? sigma(0) / sigma(2) : 0.0) +
                           ", needs >= 1e-6)");
  }
  // Centred, each target coordinate (a row of [A | t]) is an independent
  // linear least-squares problem sharing the design matrix f.
  const Eigen::Matrix3d linear_t = f.colPivHouseholderQr().solve(g);
  AffineTransform out;
  out.linear = linear_t.transpose();
  out.translation = (to_mean - from_mean * linear_t).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(out.linear);
  const Eigen::Vector3d s = svd.singularValues();
  if (!(s(0) > 0) || s(2) < kMinSpreadRatio * s(0) || !out.linear.allFinite()) {
    return InvalidArgument(
        "affine fit: the target points are degenerate (the fitted linear "
        "part is singular)");
  }
  return out;
}

AffineTransform FitSimilarity(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to) {
  const Eigen::Matrix4d m = Eigen::umeyama(from, to, true);
  AffineTransform t;
  t.linear = m.topLeftCorner<3, 3>();
  t.translation = m.topRightCorner<3, 1>();
  return t;
}

}  // namespace pointmark
