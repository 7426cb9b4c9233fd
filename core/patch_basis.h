// One patch's spectral basis (docs/method.md embedding steps 2-3): the m
// eigenvectors of its kNN graph Laplacian above the null space, rounded to
// float32. Shared by Embed, Verify and ComputePatchBasis; thread-safe.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "base/status.h"
#include "core/watermark.h"

namespace pointmark {

// The rows `idx` of `all`, in that order.
Eigen::MatrixX3d Gather(const Eigen::MatrixX3d& all, const std::vector<int32_t>& idx);

// m = floor(a / u) for a patch of `points` points.
int PatchEigenvectorCount(size_t points, const WatermarkParams& params);

// The basis of the patch whose points are `points`. kInvalidArgument when the
// patch graph has so many components that m eigenvectors do not fit above them.
Result<PatchBasis> BasisOfPatch(const Eigen::MatrixX3d& points, const WatermarkParams& params);

// kDataLoss unless `basis` is `points` x m with m eigenvalues.
Status CheckBasisShape(const PatchBasis& basis, size_t patch, size_t points,
                       const WatermarkParams& params);

}  // namespace pointmark
