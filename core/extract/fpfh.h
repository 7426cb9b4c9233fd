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

}  // namespace pointmark
