// Moving-least-squares (MLS) resampling: docs/method.md extraction step 2.
//
// Every query point (a registered ORIGINAL point) is projected onto the MLS
// surface of a point set (the suspect), following Levin's two-step projection:
//   1. a local reference plane H through the surface neighbours of the query,
//      fitted by weighted least squares with Gaussian weights
//      theta(d) = exp(-d^2 / h^2);
//   2. a bivariate polynomial height field g(u, v) over H, fitted by weighted
//      least squares around the foot point r of the query on H;
// the projection is r + g(0, 0) * n. Queries with no surface point nearby are
// reported as not covered and left unchanged (a cropped suspect must not drag
// the missing part of the original onto whatever surface is closest).
//
// Thread safety: ProjectOntoSurface and InterpolateAttributes are reentrant;
// the KdTree is only read. Results are deterministic: each query is computed
// independently, whatever the number of threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/kd_tree.h"

namespace pointmark {

struct MlsOptions {
  // Surface neighbours per query. 0 = adapt to the density ratio:
  //   k = clamp(round(kMlsReferenceNeighbors * (s_query / s_surface)^2), 10, 40)
  // with s_* the median nearest-neighbour spacing of each set and
  // kMlsReferenceNeighbors = 16. The support then covers about the same area
  // of the original (about 16 original spacings) whatever the suspect's
  // density, so the watermark's highest frequencies (wavelength of 5-6
  // spacings) are not blurred on dense suspects, and a sparse suspect (90 %
  // removed) still gets the 10 points a quadratic fit needs. Default 0.
  int neighbors = 0;
  // A query is covered when the surface has a point within this distance
  // (coordinate units). 0 = auto: max(3 * s_query, 2 * s_surface), so that
  // a uniformly thinned suspect still covers every query while the far side
  // of a crop does not. Default 0.
  double coverage_radius = 0;
  // Degree of the height polynomial: 1 (plane only) or 2 (quadratic, the
  // default; it follows curvature without the ringing of higher degrees).
  int polynomial_degree = 2;
  // Gaussian bandwidth h as a multiple of the distance to the farthest of the
  // k neighbours. Default 0.5: the nearest third of the neighbours dominate.
  double bandwidth_factor = 0.5;
  // Worker threads; 0 = hardware concurrency. Default 0.
  int threads = 0;
  // The queries' median nearest-neighbour spacing (MedianSpacing of a
  // KdTree of the queries) when the caller already has it, for the auto
  // rules above; 0 = measure it here, which builds that tree. Default 0.
  double query_spacing = 0;
};

// The adaptive rule's reference neighbour count (see MlsOptions::neighbors).
inline constexpr int kMlsReferenceNeighbors = 16;

struct MlsProjection {
  // One row per query: its projection on the surface; rows not covered hold
  // the query unchanged.
  Eigen::MatrixX3d points;
  // 1 when the surface has a point within coverage_radius of the query.
  std::vector<uint8_t> covered;
  // The radius and neighbour count actually used (after the auto rules).
  double coverage_radius = 0;
  int neighbors_used = 0;
};

// Projects every row of `queries` onto the MLS surface of `surface`.
// Fails with kInvalidArgument for an empty query set, a surface with fewer
// than 3 points, non-finite queries or out-of-range options; kCancelled when
// progress asks to stop (polled between batches of queries). Progress stage:
// "mls".
Result<MlsProjection> ProjectOntoSurface(const Eigen::MatrixX3d& queries, const KdTree& surface,
                                         const MlsOptions& options, const Progress& progress = {});

// `points` projected onto their own MLS surface by the rules above (the
// queries are the surface, so the neighbour ratio is 1 and the support covers
// the same area as for a suspect of equal density): Verify's reference
// (VerifyOptions::reference_resampling). Errors as ProjectOntoSurface.
Result<Eigen::MatrixX3d> ProjectOntoOwnSurface(const Eigen::MatrixX3d& points, int threads);

// Attributes (e.g. colors) at the query points: the inverse-distance weighted
// average of the attributes of the k nearest surface points (an exact hit
// takes that point's attribute). `surface_attributes` has one row per surface
// point; k is clamped to [1, surface.size()].
Eigen::MatrixX3d InterpolateAttributes(const Eigen::MatrixX3d& queries, const KdTree& surface,
                                       const Eigen::MatrixX3d& surface_attributes, int k);

}  // namespace pointmark
