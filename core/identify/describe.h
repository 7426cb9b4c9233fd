// Internal to core/identify: one cloud's descriptors at one voxel size, the
// same way for an asset's signature and for a suspect at Rank time (the two
// must match for their descriptors to be comparable).
#pragma once

#include <Eigen/Core>
#include <string_view>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/extract/fpfh.h"

namespace pointmark {

struct Description {
  Eigen::MatrixX3d positions;           // the kept downsampled points
  FpfhMatrix descriptors;               // one per row of `positions`
  Eigen::Index downsampled_points = 0;  // before the subset
};

// DescribeCloud (core/extract/fpfh.h), then keeps at most `max_descriptors`
// of the non-empty descriptors: a farthest-point subset of their positions
// (starting from the first in voxel order), so the kept ones cover the cloud
// evenly. kFailedPrecondition (naming `which`) when fewer than `min_points`
// voxels, or points with a neighbour in the radius, remain. Over
// `options.max_points` voxels: an empty description with its
// downsampled_points set.
Result<Description> DescribeAtVoxel(const Eigen::MatrixX3d& points, double voxel,
                                    const DescribeOptions& options, int max_descriptors,
                                    std::string_view which, const Progress& progress = {});

// Indices of a farthest-point subset of `points` of size min(count, rows),
// starting at row 0; ties go to the lowest index. O(rows * count).
std::vector<Eigen::Index> FarthestPointSubset(const Eigen::MatrixX3d& points, Eigen::Index count);

}  // namespace pointmark
