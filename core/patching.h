// Top-down PCA patching (docs/method.md embedding step 1).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "base/status.h"

namespace pointmark {

// Splits `points` recursively by the plane through the median along the
// principal axis until every patch has fewer than 2 * target points. Patches
// therefore hold [target, 2*target) points when N >= target, and are listed
// depth-first (lower half first). Within a patch, indices are increasing.
// Deterministic: the axis is the covariance's top eigenvector with its
// largest-magnitude component positive (the first such), the lower half of a
// set of n points is the floor(n / 2) smallest along it, and ties are broken
// by point index.
// Fails when target < 1 or N < target.
Result<std::vector<std::vector<int32_t>>> BuildPatches(const Eigen::MatrixX3d& points, int target);

}  // namespace pointmark
