// The pictures of a claim report (evidence/views.h) from a test's results:
// used by the server for its claims and by the lab for local reports.
//
// Thread safety: a pure function.
#pragma once

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"

namespace pointmark::report {

// Points per picture (original, suspect): enough to show a shape, small
// enough to sign and embed (about 36 KB each, base64).
inline constexpr size_t kViewPoints = 3000;

// Up to kViewPoints of the original and of the suspect mapped by the report's
// registration into the original's frame, each suspect point with the
// z-score of the original patch it falls in (the nearest sampled original
// point's; none when that patch was not tested). `patches` are the record's
// point indices per patch. kInvalidArgument from EncodeViews only.
Result<nlohmann::json> ViewsOf(const PointCloud& original,
                               const std::vector<std::vector<int32_t>>& patches,
                               const PointCloud& suspect, const VerifyReport& report);

}  // namespace pointmark::report
