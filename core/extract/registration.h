// Registration of a suspect cloud to the original: docs/method.md extraction
// step 1. Finds the transform that maps the suspect into the original's frame,
// so that MLS resampling (core/mls.h) can compare them point for point.
//
// Automatic registration (kAuto without correspondences) tries hypotheses in
// order of cost and keeps the one the geometry prefers:
//   1. the identity (a copy left in place), accepted at once when its ICP
//      residual is small;
//   2. the PCA alignments (every proper axis-sign candidate) and the global
//      registration (global_registration.h: FPFH + RANSAC, any pose, partial
//      or cluttered suspects), each refined by trimmed ICP;
//   3. the affine ones: affine ICP from the best similarity, and the global
//      registration of the two clouds whitened by their covariances (which
//      turns an affine copy into a rotated one; after the similarity search,
//      only while the time budget has a quarter second left).
// The choice uses overlap and residual only, never the detection statistic,
// so the p-value needs no correction for it (docs/method.md). Correspondences
// (>= 4 pairs, the paper used 7) give the affine fit directly, refined by
// affine ICP.
//
// Thread safety: all functions are reentrant.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/extract/global_registration.h"
#include "core/geometry/affine_transform.h"

namespace pointmark {

enum class RegistrationMode {
  kAuto,    // affine + ICP with >= 4 correspondences, else the hypotheses above
  kPca,     // PCA sign candidates + similarity ICP (correspondences ignored)
  kGlobal,  // global registration + similarity ICP (correspondences ignored)
  kIcp,     // similarity ICP from the identity (correspondences ignored)
  kAffine,  // affine least squares from >= 4 correspondences + affine ICP
  kNone,    // identity: the suspect is already in the original's frame
};

// "auto", "pca", "global", "icp", "affine", "none".
std::string_view RegistrationModeName(RegistrationMode mode);
// The inverse of RegistrationModeName; the empty name is kAuto (an unset
// request field). Any other name is kInvalidArgument naming the accepted ones.
Result<RegistrationMode> ParseRegistrationMode(std::string_view name);

// One user-given pair: the same feature in the original and in the suspect.
struct Correspondence {
  Eigen::Vector3d original;
  Eigen::Vector3d suspect;
};

struct RegistrationOptions {
  RegistrationMode mode = RegistrationMode::kAuto;  // Default: kAuto.
  // ICP iterations for the final refinement. 0 disables ICP (kAffine then
  // returns the plain correspondence fit, method "affine"). Default 60.
  int icp_iterations = 60;
  // Trimmed ICP: share of nearest-neighbour pairs (closest first) each
  // iteration fits, and over which `rms` is measured, in (0, 1]. Default 0.8.
  double trim_fraction = 0.8;
  // Similarity (true) or rigid (false) ICP for kAuto / kPca / kIcp. Default true.
  bool allow_scale = true;
  // Scale-collapse guard: ICP may not change the scale (the singular values of
  // the linear part) by more than this factor from its starting candidate.
  // Default 1.5.
  double max_scale_change = 1.5;
  // ICP uses at most this many suspect points (an even stride through the
  // rows, deterministic) for the final refinement. Default 5000.
  int max_icp_points = 5000;
  // Candidates (identity, 4 PCA signs) are screened with this many points and
  // `candidate_iterations` iterations before the best is refined. Default 1000, 30.
  int max_candidate_points = 1000;
  int candidate_iterations = 30;
  // kAuto accepts the identity candidate without trying PCA when its trimmed
  // RMS is below this fraction of the original's median point spacing (an
  // untransformed copy: marked, cropped, thinned, resampled or lightly
  // noised; a watermark moves points by about 0.2 spacings). Default 0.5.
  double identity_accept_spacing = 0.5;
  // ... or below this distance (original units), whichever is larger: what
  // the caller knows a copy in place may show. Verify sets 1.5 times the
  // mark's RMS displacement, which on a large, dense cloud exceeds half a
  // spacing (a 1M-point tile of bunnies went through the whole hypothesis
  // search: 9.8 s). Default 0.
  double identity_accept_distance = 0;
  // `overlap` counts suspect points within this many original point spacings
  // of the original after registration. Default 1.5.
  double overlap_spacing = 1.5;
  // kAuto: a hypothesis beats the one before it (identity, then PCA, then
  // global, then affine) only with an overlap higher by this much, or an
  // overlap within it and a residual below `residual_margin` times the
  // incumbent's: the simpler explanation wins ties. Default 0.03 and 0.8.
  double overlap_margin = 0.03;
  double residual_margin = 0.8;
  // kAuto tries the global registration when no earlier hypothesis reaches
  // this overlap, and the affine hypotheses when none reaches
  // `affine_overlap` and the RMS distance of the overlapping points exceeds
  // `affine_residual` overlap radii (a tight partial fit is a crop or
  // clutter, a loose one a stretch). Default 0.9, 0.9 and 0.4.
  double global_overlap = 0.9;
  double affine_overlap = 0.9;
  double affine_residual = 0.4;
  // Affine hypotheses must keep every singular value of their linear part
  // within this factor of the similarity's scale: a guard against collapse
  // onto a plane. Default 2.5.
  double max_anisotropy = 2.5;
  // The global registration's options; its time budget is the whole call's
  // (the affine hypotheses get what the similarity ones left, at least 0.5 s).
  GlobalRegistrationOptions global;
  // The original's descriptors, from ComputeOriginalFeatures(original,
  // global) at embedding time; not owned, may be null (then computed here when
  // needed, about 0.1 s per 35k points).
  const OriginalFeatures* original_features = nullptr;
  // kAuto and kGlobal without correspondences: register by this pose alone
  // (suspect -> original, such as the one identify's ranking fitted),
  // refined by similarity ICP near the original ("hint+icp"), instead of the
  // hypothesis search. A quick test a caller may follow with the full search
  // (and must then count both tests in any correction). Default: none.
  std::optional<AffineTransform> pose_hint;
};

struct RegistrationResult {
  // Maps suspect coordinates into the original's frame.
  AffineTransform suspect_to_original;
  // "none", "icp" (from the identity), "pca+icp", "global+icp",
  // "global+affine-icp", "whitened-global+affine-icp", "pca+affine-icp",
  // "affine", "affine+icp" (from correspondences).
  std::string method;
  // RMS distance from the transformed suspect points (the ICP sample) to
  // their nearest original point, over the trimmed set, in original units.
  double rms = 0;
  // Share of the sampled suspect points within `overlap_spacing` original
  // spacings of an original point after registration, in [0, 1].
  double overlap = 0;
  // Median nearest-neighbour spacing of the original (the unit of the two
  // spacing options), in original units.
  double original_spacing = 0;
  // The global registration hit its time budget: the result may depend on
  // the machine's speed.
  bool budget_exhausted = false;
  // Why the hypotheses were weak when the best overlap is below 0.5 (e.g.
  // "global registration: found no consistent sample"), else empty.
  std::string note;
};

// Maps `suspect` into the frame of `original` (see RegistrationMode).
// Fails with kInvalidArgument for empty or non-finite clouds, clouds with
// fewer than 4 points (except kNone), options out of range, kAffine (or
// kAuto) with 1-3 correspondences ("affine registration needs at least 4
// correspondences, got 2") or degenerate ones (coplanar); kCancelled when
// progress asks to stop. Progress stage: "registration".
Result<RegistrationResult> Register(const Eigen::MatrixX3d& original,
                                    const Eigen::MatrixX3d& suspect,
                                    const std::vector<Correspondence>& correspondences,
                                    const RegistrationOptions& options,
                                    const Progress& progress = {});

// Parses a correspondence file: one pair per line, "ox oy oz sx sy sz"
// (original point, then suspect point; whitespace or commas separate), '#'
// starts a comment, blank lines are skipped. Errors name the line
// ("line 3: expected 6 numbers, got 5").
Result<std::vector<Correspondence>> ParseCorrespondences(std::string_view text);

// The affine map suspect -> original fitted to >= 4 pairs by linear least
// squares, one row of the 3x4 matrix [A | t] at a time (the paper's tool).
// Fails with kInvalidArgument on fewer than 4 pairs or coplanar points.
Result<AffineTransform> FitAffine(const std::vector<Correspondence>& pairs);

}  // namespace pointmark
