// Registration of a suspect cloud to the original: docs/method.md extraction
// step 1. Finds the transform that maps the suspect into the original's frame,
// so that MLS resampling (core/mls.h) can compare them point for point.
//
// Automatic registration undoes similarity transforms (rotation, uniform
// scale, translation): PCA alignment with every proper axis-sign candidate
// (the PCA frame's signs are ambiguous on symmetric objects) plus the identity,
// each refined by trimmed ICP (core/icp.h), the best kept. Affine transforms
// need user-given correspondences (>= 4 pairs, the paper used 7), then affine
// ICP refines the fit.
//
// Thread safety: all functions are reentrant.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/affine_transform.h"

namespace pointmark {

enum class RegistrationMode {
  kAuto,    // affine + ICP with >= 4 correspondences, else identity / PCA + ICP
  kPca,     // PCA sign candidates + similarity ICP (correspondences ignored)
  kIcp,     // similarity ICP from the identity (correspondences ignored)
  kAffine,  // affine least squares from >= 4 correspondences + affine ICP
  kNone,    // identity: the suspect is already in the original's frame
};

// "auto", "pca", "icp", "affine", "none".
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
  // `overlap` counts suspect points within this many original point spacings
  // of the original after registration. Default 1.5.
  double overlap_spacing = 1.5;
};

struct RegistrationResult {
  // Maps suspect coordinates into the original's frame.
  AffineTransform suspect_to_original;
  // "none", "icp" (from the identity), "pca+icp", "affine", "affine+icp".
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
