#include "core/identify/describe.h"

#include <limits>
#include <string>
#include <vector>

namespace pointmark {

std::vector<Eigen::Index> FarthestPointSubset(const Eigen::MatrixX3d& points, Eigen::Index count) {
  const Eigen::Index n = points.rows();
  std::vector<Eigen::Index> out;
  if (n == 0 || count <= 0) return out;
  if (count >= n) {
    out.resize(static_cast<size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) out[static_cast<size_t>(i)] = i;
    return out;
  }
  out.reserve(static_cast<size_t>(count));
  std::vector<double> d2(static_cast<size_t>(n), std::numeric_limits<double>::infinity());
  Eigen::Index next = 0;
  for (Eigen::Index k = 0; k < count; ++k) {
    out.push_back(next);
    const Eigen::RowVector3d p = points.row(next);
    double best = -1;
    Eigen::Index arg = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      double& d = d2[static_cast<size_t>(i)];
      d = std::min(d, (points.row(i) - p).squaredNorm());
      if (d > best) {
        best = d;
        arg = i;
      }
    }
    next = arg;
  }
  return out;
}

Result<Description> DescribeAtVoxel(const Eigen::MatrixX3d& points, double voxel,
                                    const DescribeOptions& options, int max_descriptors,
                                    std::string_view which, const Progress& progress) {
  PM_ASSIGN_OR_RETURN(DescribedCloud cloud, DescribeCloud(points, voxel, options, which, progress));
  const Eigen::MatrixX3d& down = cloud.points;
  const FpfhMatrix& fpfh = cloud.fpfh;
  if (fpfh.rows() == 0) {
    Description skipped;
    skipped.downsampled_points = down.rows();
    return skipped;
  }
  // A point with no neighbour in the radius has an empty descriptor: it
  // would match every other empty one.
  std::vector<Eigen::Index> described;
  for (Eigen::Index i = 0; i < fpfh.rows(); ++i) {
    if (fpfh.row(i).sum() > 0) described.push_back(i);
  }
  if (static_cast<int>(described.size()) < options.min_points) {
    return FailedPrecondition(std::string(which) + " has " + std::to_string(described.size()) +
                              " points with neighbours within the descriptor radius, needs " +
                              std::to_string(options.min_points));
  }
  Eigen::MatrixX3d candidates(static_cast<Eigen::Index>(described.size()), 3);
  for (size_t i = 0; i < described.size(); ++i)
    candidates.row(static_cast<Eigen::Index>(i)) = down.row(described[i]);
  const std::vector<Eigen::Index> kept = FarthestPointSubset(candidates, max_descriptors);
  Description d;
  d.downsampled_points = down.rows();
  d.positions.resize(static_cast<Eigen::Index>(kept.size()), 3);
  d.descriptors.resize(static_cast<Eigen::Index>(kept.size()), kFpfhBins);
  for (size_t i = 0; i < kept.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    d.positions.row(row) = candidates.row(kept[i]);
    d.descriptors.row(row) = fpfh.row(described[static_cast<size_t>(kept[i])]);
  }
  return d;
}

}  // namespace pointmark
