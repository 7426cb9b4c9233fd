// JSON views of the method's results, for `--json` output.
#pragma once

#include <nlohmann/json.hpp>

#include "core/watermark.h"

namespace pointmark::lab {

nlohmann::json ParamsToJson(const WatermarkParams& params);
nlohmann::json DistortionToJson(const Distortion& distortion);
// decision, c_hat, p_value, ..., and per patch points, coverage, correlation.
nlohmann::json ReportToJson(const VerifyReport& report);

}  // namespace pointmark::lab
