// Resampling attack: a new sample of the same surface (the paper's Figure 13,
// done with Pointshop3D's brush tool), none of whose points is an original one.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"
#include "core/geometry/kd_tree.h"
#include "core/geometry/mls.h"

namespace pointmark {

using attack_internal::CheckCloud;
using attack_internal::CheckRange;

namespace {

// Tangent directions at a point (the two largest principal axes of its
// neighbourhood) and the local spacing estimated from the neighbourhood radius.
struct LocalFrame {
  Eigen::Vector3d tangent1, tangent2;
  double spacing;
};

LocalFrame FrameAt(const KdTree& tree, const Eigen::Vector3d& p, int k,
                   std::vector<Neighbor>* found) {
  tree.Knn(p, k + 1, found);  // the point itself plus k others
  const Eigen::MatrixX3d& points = tree.points();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Neighbor& n : *found) mean += points.row(n.index).transpose();
  mean /= static_cast<double>(found->size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Neighbor& n : *found) {
    const Eigen::Vector3d d = points.row(n.index).transpose() - mean;
    covariance += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);  // ascending
  LocalFrame frame;
  frame.tangent1 = eigen.eigenvectors().col(2);
  frame.tangent2 = eigen.eigenvectors().col(1);
  // k points in a disc of radius r_k: one point per pi r_k^2 / k of area.
  frame.spacing = std::sqrt(found->back().distance2) * std::sqrt(std::numbers::pi / k);
  return frame;
}

}  // namespace

Result<PointCloud> ResampleSurface(const PointCloud& cloud, const ResampleOptions& options,
                                   const Progress& progress) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  if (!(options.fraction > 0 && options.fraction <= 1)) {
    return InvalidArgument("fraction must be in (0, 1], got " + FormatNumber(options.fraction));
  }
  if (!(options.min_offset > 0 && options.min_offset <= options.max_offset &&
        options.max_offset <= 2)) {
    return InvalidArgument("offsets need 0 < min_offset <= max_offset <= 2, got " +
                           FormatNumber(options.min_offset) + " and " +
                           FormatNumber(options.max_offset));
  }
  PM_RETURN_IF_ERROR(CheckRange("neighbors", options.neighbors, 3, 64));
  const Eigen::Index n = cloud.size();
  if (n <= options.neighbors) {
    return InvalidArgument(
        "the cloud has " + std::to_string(n) +
        " points, resampling with neighbors = " + std::to_string(options.neighbors) +
        " needs at least " + std::to_string(options.neighbors + 1));
  }
  PM_ASSIGN_OR_RETURN(const KdTree tree, KdTree::Build(cloud.positions));
  attack_internal::Random random(options.seed);

  // The resampled area: all points, or a ball holding the requested share.
  std::vector<int> area;
  if (options.fraction == 1) {
    area.resize(n);
    for (int i = 0; i < static_cast<int>(n); ++i) area[i] = i;
  } else {
    const auto count =
        std::max<Eigen::Index>(1, std::llround(options.fraction * static_cast<double>(n)));
    const Eigen::Vector3d center =
        cloud.positions.row(static_cast<Eigen::Index>(random.Below(n))).transpose();
    for (const Neighbor& nb : tree.Knn(center, static_cast<int>(count))) area.push_back(nb.index);
    std::sort(area.begin(), area.end());
  }

  // Each replaced row gets a new point grown from a random point of the area.
  const Eigen::Index m = static_cast<Eigen::Index>(area.size());
  Eigen::MatrixX3d queries(m, 3);
  std::vector<int> sources(m);
  std::vector<Neighbor> found;
  for (Eigen::Index r = 0; r < m; ++r) {
    sources[r] = area[random.Below(area.size())];
    const Eigen::Vector3d p = cloud.positions.row(sources[r]).transpose();
    const LocalFrame frame = FrameAt(tree, p, options.neighbors, &found);
    const double length =
        frame.spacing *
        (options.min_offset + (options.max_offset - options.min_offset) * random.Uniform());
    const double angle = 2.0 * std::numbers::pi * random.Uniform();
    queries.row(r) =
        (p + length * (std::cos(angle) * frame.tangent1 + std::sin(angle) * frame.tangent2))
            .transpose();
  }
  // Uncovered queries (only where the local spacing is large against the MLS
  // coverage radius) stay in the tangent plane: still near the surface.
  PM_ASSIGN_OR_RETURN(const MlsProjection projection,
                      ProjectOntoSurface(queries, tree, options.mls, progress));

  PointCloud out = cloud;
  for (Eigen::Index r = 0; r < m; ++r) {
    out.positions.row(area[r]) = projection.points.row(r);
    if (cloud.has_colors()) out.colors.row(area[r]) = cloud.colors.row(sources[r]);
  }
  return out;
}

}  // namespace pointmark
