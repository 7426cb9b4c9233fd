// Global registration without correspondences: finds the similarity transform
// (rotation, uniform scale, translation) that maps a suspect cloud in any pose
// onto the original, when PCA frames are useless (crops, clutter, single-view
// rescans). Stage 1 of docs/method.md extraction step 1 when no pose prior
// exists; the result feeds the existing trimmed ICP.
//
// Method: FPFH descriptors matched mutually, RANSAC over 3-point samples
// with a scale-free consistency check, then trimmed similarity ICP (after Rusu
// et al. 2009 and Zhou et al. 2016); the steps are the named functions of
// global_registration.cc. Deterministic for a given input and options unless
// the time budget ends the search (reported as `budget_exhausted`).
//
// Cost (2 cores, RelWithDebInfo): 0.1-0.3 s for the bunny (35k points) or a
// 114k-point scan with the original's features precomputed; up to the budget
// when noise or clutter trigger scale trials.
//
// Thread safety: reentrant; descriptors are computed on `threads` threads.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "base/progress.h"
#include "base/status.h"
#include "core/extract/fpfh.h"
#include "core/geometry/affine_transform.h"

namespace pointmark {

// A refined pose may leave [min_scale, max_scale] by this factor and still
// count (ICP moves the scale a little after the RANSAC fit).
inline constexpr double kScaleSlack = 1.1;

struct GlobalRegistrationOptions {
  // Original voxel size as a fraction of its bounding-box diagonal. Default 0.02.
  double voxel_fraction = 0.02;
  // Neighbours for the PCA normals of the downsampled points. Default 16.
  int normal_neighbors = 16;
  // FPFH radius in voxels (of each cloud's own voxel). Default 5.
  double feature_radius_voxels = 5;
  // Each downsampled cloud needs at least this many points. Default 30.
  int min_points = 30;
  // Allowed scale of the suspect -> original map. Default [0.5, 2].
  double min_scale = 0.5;
  double max_scale = 2;
  // Edge-length ratios of a RANSAC sample must agree within this relative
  // tolerance (max ratio / min ratio <= 1 + tolerance). Default 0.1.
  double ratio_tolerance = 0.1;
  // RANSAC inlier distance, in original voxels. Default 1.5.
  double inlier_voxels = 1.5;
  // RANSAC iteration cap, early-stop confidence and the floor of samples
  // drawn per scale trial before the confidence rule may stop (a wrong pose
  // with many inliers would otherwise end the search before the right one
  // is seen). Default 1,000,000, 0.9999 and 20,000.
  int max_iterations = 1000000;
  double confidence = 0.9999;
  int min_iterations = 20000;
  // Wall-time budget in seconds for the whole call, checked in the RANSAC
  // loop (features and ICP are not interrupted; the first scale trial always
  // draws 2048 samples). Default 1.5.
  double time_budget_seconds = 1.5;
  // Scale trials: when the best hypothesis explains fewer than
  // `accept_inlier_ratio` of the correspondences, the suspect voxel is
  // retried at sqrt(2) steps around the spacing estimate (smaller first),
  // at most `max_scale_trials` voxels in all, while less than half the time
  // budget is spent; a later attempt replaces the best when its inlier ratio
  // is 1.5 times higher. Default 5 and 0.1.
  int max_scale_trials = 5;
  double accept_inlier_ratio = 0.1;
  // RANSAC seed. Default 1.
  uint64_t seed = 1;
  // Final trimmed similarity ICP: iterations per round (two rounds), trimmed
  // share, at most this many suspect points. Default 30, 0.9, 5000.
  int icp_iterations = 30;
  double trim_fraction = 0.9;
  int max_icp_points = 5000;
  // Worker threads for normals and descriptors (0 = all cores). Default 0.
  int threads = 0;
};

// The original's side of the registration, computable once at embedding time.
struct OriginalFeatures {
  Eigen::MatrixX3d points;  // voxel-downsampled original
  FpfhMatrix fpfh;          // one descriptor per row of `points`
  double voxel = 0;         // voxel size used, in original units
  double spacing = 0;       // median nearest-neighbour spacing of the FULL original
  // Not for registration, but also derived from the original alone and kept
  // with it: the original's own MLS projection minus the original, rounded to
  // float (Verify's reference, docs/method.md extraction step 2), one row per
  // original point; empty when not derived (AddOwnSurfaceReference).
  Eigen::MatrixX3f own_surface_offsets;
};

struct GlobalRegistrationResult {
  // Maps suspect coordinates into the original's frame (a similarity).
  AffineTransform suspect_to_original;
  int original_points = 0;   // after downsampling
  int suspect_points = 0;    // after downsampling
  double suspect_voxel = 0;  // in suspect units
  int correspondences = 0;   // descriptor matches RANSAC drew from
  int inliers = 0;           // matches consistent with the RANSAC estimate
  int iterations = 0;        // RANSAC samples drawn, over all scale trials
  int scale_trials = 0;      // suspect voxels tried
  // Share of the downsampled suspect points within `inlier_voxels` original
  // voxels of an original point after refinement, in [0, 1].
  double fitness = 0;
  // Trimmed RMS distance (trim_fraction) from the ICP points after
  // refinement to the original, in original units.
  double rms = 0;
  // The time budget ended RANSAC or cut the scale trials short: the result
  // may then depend on the machine's speed.
  bool budget_exhausted = false;
};

// Downsamples `original`, estimates normals and FPFH (steps 1-2 above).
// Fails with kInvalidArgument for non-finite points or options out of range,
// kFailedPrecondition for a degenerate cloud ("original has 12 points after
// downsampling, needs 30", collinear or coplanar points).
Result<OriginalFeatures> ComputeOriginalFeatures(const Eigen::MatrixX3d& original,
                                                 const GlobalRegistrationOptions& options);

// Registers `suspect` to `original` (see above). Errors as for
// ComputeOriginalFeatures, naming "suspect"; kFailedPrecondition when no
// consistent sample is found; kCancelled on request (polled in RANSAC).
// Progress stage: "global registration".
Result<GlobalRegistrationResult> RegisterGlobally(const Eigen::MatrixX3d& original,
                                                  const Eigen::MatrixX3d& suspect,
                                                  const GlobalRegistrationOptions& options,
                                                  const Progress& progress = {});

// The same with the original's features precomputed by
// ComputeOriginalFeatures (with the same options) from `original`.
Result<GlobalRegistrationResult> RegisterGlobally(const Eigen::MatrixX3d& original,
                                                  const OriginalFeatures& features,
                                                  const Eigen::MatrixX3d& suspect,
                                                  const GlobalRegistrationOptions& options,
                                                  const Progress& progress = {});

}  // namespace pointmark
