// Internal to core/identify: one cloud's descriptors at one voxel size, the
// same way for an asset's signature and for a suspect at Rank time (the two
// must match for their descriptors to be comparable).
#pragma once

#include <Eigen/Core>
#include <string_view>

#include "base/progress.h"
#include "base/status.h"
#include "core/extract/fpfh.h"

namespace pointmark {

struct DescribeOptions {
  int normal_neighbors = 16;
  double feature_radius_voxels = 5;
  int min_points = 30;
  int max_descriptors = 1000;
  // More downsampled points than this (0 = no limit): return an empty
  // description (its downsampled_points set) without computing descriptors.
  Eigen::Index max_downsampled = 0;
  int threads = 0;
};

struct Description {
  Eigen::MatrixX3d positions;           // the kept downsampled points
  FpfhMatrix descriptors;               // one per row of `positions`
  Eigen::Index downsampled_points = 0;  // before the subset
};

// Voxel-downsamples `points`, estimates PCA normals and FPFH over all the
// downsampled points, then keeps at most `max_descriptors` of the non-empty
// descriptors: a farthest-point subset of their positions (starting from the
// first in voxel order), so the kept ones cover the cloud evenly. kFailedPrecondition
// (naming `which`) when fewer than `min_points` voxels remain.
Result<Description> DescribeAtVoxel(const Eigen::MatrixX3d& points, double voxel,
                                    const DescribeOptions& options, std::string_view which,
                                    const Progress& progress = {});

// kFailedPrecondition naming `which` when the points all coincide or lie on a
// line or a plane (PCA spread ratio below 1e-3, as global registration).
Status CheckNotFlat(const Eigen::MatrixX3d& points, std::string_view which);

// Indices of a farthest-point subset of `points` of size min(count, rows),
// starting at row 0; ties go to the lowest index. O(rows * count).
std::vector<Eigen::Index> FarthestPointSubset(const Eigen::MatrixX3d& points, Eigen::Index count);

}  // namespace pointmark
