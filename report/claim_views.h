// The pictures of a claim report (evidence/views.h) from a test's results:
// used by the server for its claims and by the lab for local reports.
//
// Thread safety: a pure function.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"

namespace pointmark::report {

// Points per picture (original, suspect): enough to show a shape, small
// enough to sign and embed (about 36 KB each, base64).
inline constexpr size_t kViewPoints = 3000;

// The original's side of the pictures: up to kViewPoints of its points, each
// with its patch (-1: none), and its bounding box. Taken while the original
// is at hand, so that the pictures can be drawn after it is gone (Trace and
// Identify draw them for the copy or candidate found).
struct OriginalSample {
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3f> points;
  std::vector<int32_t> patch;  // one per point
};
// `patches` are the record's point indices per patch.
OriginalSample SampleOriginal(const PointCloud& original,
                              const std::vector<std::vector<int32_t>>& patches);

// The pictures of a test: the sample, and up to kViewPoints of the suspect
// mapped by the report's registration into the original's frame, each with
// the z-score of the original patch it falls in (the nearest sampled point's;
// none when that patch was not tested). kInvalidArgument from EncodeViews only.
Result<nlohmann::json> ViewsOf(const OriginalSample& original, const PointCloud& suspect,
                               const VerifyReport& report);

}  // namespace pointmark::report
