// Voxel-grid downsampling and Fast Point Feature Histograms (FPFH; Rusu,
// Blodow and Beetz, ICRA 2009): the local shape descriptors that let global
// registration (global_registration.h) pair points of two clouds without
// knowing their relative pose.
//
// The descriptor is the standard SPFH/FPFH construction with 11 bins per
// angular feature (33 in all), made sign-invariant: PCA normals have no sign
// and no orientation rule survives rotation + crop (core/geometry/normals.h),
// so each pair feature is taken in absolute value. For a pair (s, t) with
// normals n_s, n_t and unit direction d from s to t, the source is the point
// whose normal is closer to perpendicular to d (smaller |n . d|), then
//   u = n_s, v = (u x d) / |u x d|, w = u x v,
//   alpha = |v . n_t|, phi = |u . d|, theta = atan2(|w . n_t|, |u . n_t|),
// binned over [0, 1], [0, 1], [0, pi/2]. Flipping either normal leaves all
// three unchanged. SPFH(p) is the three histograms over p's neighbours within
// the radius, each normalised to sum 1; FPFH(p) = SPFH(p) + 1/K sum_k w_k
// SPFH(k) with w_k = radius / max(d_k, radius / 10) (the PCL 1/d weight made
// scale-free), and each 11-bin block is finally normalised to sum 100.
//
// Units: `voxel` and `radius` are in the cloud's units; the descriptor itself
// is invariant to rotation, translation and uniform scale when the radius
// scales with the cloud. Complexity: downsampling O(n log n); FPFH
// O(n m) for m neighbours within the radius, plus the radius searches.
// Thread safety: reentrant; ComputeFpfh runs on `threads` worker threads
// (base/parallel.h) and only reads its inputs. Results are deterministic and
// independent of the thread count.
#pragma once

#include <Eigen/Core>
#include <string_view>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/kd_tree.h"

namespace pointmark {

inline constexpr int kFpfhBins = 33;
using FpfhMatrix = Eigen::Matrix<float, Eigen::Dynamic, kFpfhBins, Eigen::RowMajor>;

// The centroid of the points in every occupied cell of the axis-aligned grid
// of cell size `voxel` anchored at the points' minimum corner, one row per
// cell, cells in lexicographic (x, y, z) order of their integer index, each
// centroid summed in input order: the same input gives the same output. Fails with kInvalidArgument
// for an empty or non-finite input, voxel <= 0, or more than 2^21 cells along
// an axis.
Result<Eigen::MatrixX3d> VoxelDownsample(const Eigen::MatrixX3d& points, double voxel);

// The FPFH descriptor of every point of `tree` (row i for tree point i) over
// its neighbours within `radius`, using `normals` (one unit row per point,
// any signs). A point with no neighbour within the radius has an all-zero
// descriptor. Fails with kInvalidArgument when the
// normals do not match the tree or radius <= 0; kCancelled on request.
Result<FpfhMatrix> ComputeFpfh(const KdTree& tree, const Eigen::MatrixX3d& normals, double radius,
                               int threads = 0, const Progress& progress = {});

// Maps `rows` FPFH rows (row-major, kFpfhBins floats each, blocks summing to
// 100 as ComputeFpfh makes them) in place to the square root of each bin's
// share of its block. The Euclidean distance between mapped rows is then the
// Hellinger distance between the histograms (as RootSIFT does for SIFT): the
// few bins where two shapes differ count as much as the dominant bins they
// share, where plain squared differences let the dominant bins decide.
// Negative entries are taken as 0.
void MapToHellinger(float* data, size_t rows);

// How a cloud is described: global registration and identify must use the
// same settings on both sides for their descriptors to be comparable.
struct DescribeOptions {
  // Neighbours for the PCA normals of the downsampled points. Default 16.
  int normal_neighbors = 16;
  // FPFH radius in voxels. Default 5.
  double feature_radius_voxels = 5;
  // The downsampled cloud needs at least this many points. Default 30.
  int min_points = 30;
  // More downsampled points than this (0 = no limit): return the
  // downsampled points without descriptors (fpfh has no rows), for callers
  // that skip a voxel size too fine to be plausible. Default 0.
  Eigen::Index max_points = 0;
  // Worker threads for the descriptors (0 = all cores). Default 0.
  int threads = 0;
};

struct DescribedCloud {
  Eigen::MatrixX3d points;  // the downsampled cloud
  FpfhMatrix fpfh;          // row i describes points.row(i)
};

// VoxelDownsample at `voxel`, PCA normals, then FPFH at radius
// feature_radius_voxels * voxel. kFailedPrecondition naming `which` when
// fewer than `min_points` voxels remain.
Result<DescribedCloud> DescribeCloud(const Eigen::MatrixX3d& cloud, double voxel,
                                     const DescribeOptions& options, std::string_view which,
                                     const Progress& progress = {});

// Rejects what no descriptor or registration can handle, naming `which`:
// fewer than 3 points or a non-finite coordinate (kInvalidArgument for the
// latter), points that all coincide, or lie on a line or a plane (PCA
// spread ratio below 1e-3; kFailedPrecondition).
Status CheckDescribable(const Eigen::MatrixX3d& points, std::string_view which);

}  // namespace pointmark
