// Trimmed iterative closest point (ICP): refines a transform that maps a
// moving point set onto a fixed one (Chetverikov et al.'s trimmed ICP: each
// iteration pairs every moving point with its nearest fixed point and fits
// the transform to the best `trim_fraction` of the pairs only, so cropped,
// noisy or outlier-ridden copies still align).
//
// Thread safety: reentrant; the KdTree is only read.
#pragma once

#include <Eigen/Core>

#include "base/progress.h"
#include "base/status.h"
#include "core/geometry/affine_transform.h"
#include "core/geometry/kd_tree.h"

namespace pointmark {

enum class IcpModel {
  kRigid,       // rotation + translation
  kSimilarity,  // rotation + uniform scale + translation
  kAffine,      // general linear part + translation
};

struct IcpOptions {
  IcpModel model = IcpModel::kSimilarity;  // Default: similarity.
  // Maximum number of iterations. Default 60.
  int iterations = 60;
  // Share of the pairs (closest first) the fit uses each iteration, in
  // (0, 1]. Default 0.8.
  double trim_fraction = 0.8;
  // Stop when no moving point moves more than this fraction of the fixed
  // set's bounding-box diagonal between two iterations. Default 1e-10.
  double tolerance = 1e-10;
  // Guard against scale collapse: the singular values of the linear part may
  // not leave [1 / max_scale_change, max_scale_change] times those of the
  // initial transform; an iteration that would leave it ends the refinement
  // and the last transform inside is kept. Default 1.5.
  double max_scale_change = 1.5;
};

struct IcpResult {
  AffineTransform transform;  // maps moving points into the fixed frame
  // RMS distance from the transformed moving points to their nearest fixed
  // point, over the trimmed pairs, in fixed-frame units.
  double rms = 0;
  int iterations = 0;            // iterations run
  bool scale_guard_hit = false;  // the refinement stopped at the guard
};

// Refines `initial` so that transform(moving) lies on `fixed`. Fails with
// kInvalidArgument when `moving` has fewer than 4 rows or options are out of
// range, kCancelled when progress asks to stop (polled every iteration).
Result<IcpResult> RefineByIcp(const KdTree& fixed, const Eigen::MatrixX3d& moving,
                              const AffineTransform& initial, const IcpOptions& options,
                              const Progress& progress = {});

// Squared distance from every row of `moved` (points already in the fixed
// frame) to its nearest point of `fixed`, in the order of the rows.
Eigen::VectorXd NearestDistances2(const KdTree& fixed, const Eigen::MatrixX3d& moved);

// The rows of `points` whose image under `transform` lies within `radius`
// of `fixed`, in order: the part of a suspect near the original (clutter and
// parts the original lacks left out).
Eigen::MatrixX3d NearRows(const KdTree& fixed, const Eigen::MatrixX3d& points,
                          const AffineTransform& transform, double radius);

// sqrt(mean of the smallest ceil(fraction * n) entries of `distances2`).
double TrimmedRms(const Eigen::VectorXd& distances2, double fraction);

}  // namespace pointmark
