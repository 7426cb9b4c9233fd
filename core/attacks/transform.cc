// Global linear attacks: similarity and affine transforms.
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <numbers>

#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"

namespace pointmark {

using attack_internal::CheckCloud;
using attack_internal::CheckRange;

namespace {

PointCloud Transform(const PointCloud& cloud, const Eigen::Matrix3d& linear,
                     const Eigen::Vector3d& translation) {
  PointCloud out = cloud;
  out.positions = (cloud.positions * linear.transpose()).rowwise() + translation.transpose();
  return out;
}

}  // namespace

Result<PointCloud> ApplySimilarity(const PointCloud& cloud, const SimilarityOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  if (!(options.scale > 0) || !std::isfinite(options.scale)) {
    return InvalidArgument("scale must be finite and > 0, got " + FormatNumber(options.scale));
  }
  if (!options.translation.allFinite()) return InvalidArgument("translation must be finite");
  Eigen::Matrix3d rotation;
  if (options.random_rotation) {
    rotation = attack_internal::Random(options.seed).Rotation();
  } else {
    const double length = options.axis.norm();
    if (!(length > 0) || !std::isfinite(length)) {
      return InvalidArgument("axis must be a finite non-zero vector");
    }
    if (!std::isfinite(options.angle_degrees)) return InvalidArgument("angle must be finite");
    rotation =
        Eigen::AngleAxisd(options.angle_degrees * std::numbers::pi / 180.0, options.axis / length)
            .toRotationMatrix();
  }
  return Transform(cloud, options.scale * rotation, options.translation);
}

Result<PointCloud> ApplyAffine(const PointCloud& cloud, const AffineOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  if (!options.linear.allFinite() || !options.translation.allFinite()) {
    return InvalidArgument("the affine map must have finite entries");
  }
  const double det = options.linear.determinant();
  const double size = options.linear.cwiseAbs().maxCoeff();
  if (!(std::abs(det) > 1e-12 * size * size * size)) {
    return InvalidArgument(
        "the linear part must be invertible: |det| = " + FormatNumber(std::abs(det)) +
        ", needs > 1e-12 * max|entry|^3 = " + FormatNumber(1e-12 * size * size * size));
  }
  return Transform(cloud, options.linear, options.translation);
}

Result<AffineOptions> RandomAffine(uint64_t seed, double magnitude) {
  PM_RETURN_IF_ERROR(CheckRange("magnitude", magnitude, 0.0, 0.25));
  attack_internal::Random random(seed);
  AffineOptions affine;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) affine.linear(r, c) += magnitude * random.Signed();
  }
  return affine;
}

}  // namespace pointmark
