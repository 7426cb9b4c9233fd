// Attacks that keep a subset of the points or reorder them: random removal,
// half-space and box crops, shuffling.
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "core/attacks/attack_internal.h"
#include "core/attacks/attacks.h"

namespace pointmark {

using attack_internal::CheckCloud;
using attack_internal::CheckRange;
using attack_internal::SelectRows;

namespace {

// round(percent * n / 100), failing when nothing would be left.
Result<Eigen::Index> RemovalCount(double percent, Eigen::Index n) {
  PM_RETURN_IF_ERROR(CheckRange("percent", percent, 0.0, 100.0, /*open_high=*/true));
  const auto removed =
      static_cast<Eigen::Index>(std::llround(percent * static_cast<double>(n) / 100.0));
  if (removed >= n) {
    return InvalidArgument("percent = " + FormatNumber(percent) + " of " + std::to_string(n) +
                           " points removes all of them; at least one must remain");
  }
  return removed;
}

}  // namespace

Result<PointCloud> RemoveRandomPoints(const PointCloud& cloud, const RemovalOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  const Eigen::Index n = cloud.size();
  PM_ASSIGN_OR_RETURN(const Eigen::Index removed, RemovalCount(options.percent, n));
  // Partial Fisher-Yates: the first `removed` slots become a uniform subset.
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  attack_internal::Random random(options.seed);
  for (Eigen::Index i = 0; i < removed; ++i) {
    const auto j = i + static_cast<Eigen::Index>(random.Below(static_cast<uint64_t>(n - i)));
    std::swap(order[i], order[j]);
  }
  std::vector<char> drop(n, 0);
  for (Eigen::Index i = 0; i < removed; ++i) drop[order[i]] = 1;
  std::vector<int> kept;
  kept.reserve(n - removed);
  for (int i = 0; i < static_cast<int>(n); ++i) {
    if (!drop[i]) kept.push_back(i);
  }
  return SelectRows(cloud, kept);
}

Result<PointCloud> CropHalfSpace(const PointCloud& cloud, const HalfSpaceCropOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  const double length = options.direction.norm();
  if (!(length > 0) || !std::isfinite(length)) {
    return InvalidArgument("direction must be a finite non-zero vector");
  }
  const Eigen::Index n = cloud.size();
  PM_ASSIGN_OR_RETURN(const Eigen::Index removed, RemovalCount(options.percent, n));
  const Eigen::Vector3d normal = options.direction / length;
  const Eigen::RowVector3d centroid = cloud.positions.colwise().mean();
  const Eigen::VectorXd t = (cloud.positions.rowwise() - centroid) * normal;

  std::vector<double> sorted(t.data(), t.data() + n);
  std::sort(sorted.begin(), sorted.end());
  // Midway between the last kept and the first removed projection.
  const Eigen::Index cut = n - removed;  // >= 1
  const double offset = removed == 0 ? sorted[n - 1] : 0.5 * (sorted[cut - 1] + sorted[cut]);
  std::vector<int> kept;
  kept.reserve(cut);
  for (int i = 0; i < static_cast<int>(n); ++i) {
    if (t[i] <= offset) kept.push_back(i);
  }
  return SelectRows(cloud, kept);
}

Result<PointCloud> CropBox(const PointCloud& cloud, const BoxCropOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  static constexpr const char* kAxes[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    const double lo = options.min_fraction[a], hi = options.max_fraction[a];
    if (!(0 <= lo && lo < hi && hi <= 1)) {
      return InvalidArgument(std::string("box on ") + kAxes[a] +
                             ": needs 0 <= min_fraction < max_fraction <= 1, got [" +
                             FormatNumber(lo) + ", " + FormatNumber(hi) + "]");
    }
  }
  const BoundingBox box = ComputeBoundingBox(cloud.positions);
  Eigen::Array3d lo, hi;
  for (int a = 0; a < 3; ++a) {
    const double extent = box.max[a] - box.min[a];
    lo[a] = box.min[a] + options.min_fraction[a] * extent;
    // A fraction of 1 must reach the extreme point exactly, whatever the rounding.
    hi[a] =
        options.max_fraction[a] == 1 ? box.max[a] : box.min[a] + options.max_fraction[a] * extent;
  }
  std::vector<int> kept;
  for (int i = 0; i < static_cast<int>(cloud.size()); ++i) {
    const Eigen::Array3d p = cloud.positions.row(i).transpose().array();
    if ((p >= lo).all() && (p <= hi).all()) kept.push_back(i);
  }
  if (kept.empty())
    return InvalidArgument("the box keeps none of the " + std::to_string(cloud.size()) + " points");
  return SelectRows(cloud, kept);
}

Result<PointCloud> ShufflePoints(const PointCloud& cloud, const ShuffleOptions& options) {
  PM_RETURN_IF_ERROR(CheckCloud(cloud));
  std::vector<int> order(cloud.size());
  std::iota(order.begin(), order.end(), 0);
  attack_internal::Random random(options.seed);
  random.Shuffle(&order);
  return SelectRows(cloud, order);
}

}  // namespace pointmark
