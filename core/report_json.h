// The one JSON schema of the method's results (docs/api.md, "JSON schema"):
// watermark parameters, distortion and the verify report. The lab prints it,
// the server stores and serves it, and the client prints the wire messages,
// whose field names are these keys (tests/server/json_schema_test.cc holds
// the two to each other).
//
// Non-finite numbers are written as null. Readers ignore unknown keys and
// keep the default of a missing one, so rows written by older versions stay
// readable when fields are added.
#pragma once

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "core/watermark.h"

namespace pointmark {

// bits, chip_rate, freq_usage, strength, patch_size (resolved: never 0),
// neighbors, prng, colors, color_strength, skip_null_space.
nlohmann::json ParamsToJson(const WatermarkParams& params);
// kInvalidArgument naming the key for a value of the wrong JSON type, or an
// unknown prng; the caller decides what that means (stored rows: kDataLoss).
Result<WatermarkParams> ParamsFromJson(const nlohmann::json& doc);

// rms, max (coordinate units), rms_fraction, max_fraction (of the bounding-box
// diagonal), color_rms (levels per channel).
nlohmann::json DistortionToJson(const Distortion& distortion);
Result<Distortion> DistortionFromJson(const nlohmann::json& doc);

// decision, p_value, log10_p_value, p_value_bound, c_hat, c_pooled, paper_rule_present,
// combined_z, patches_tested, colors_checked, registration, registration_rms,
// registration_linear (9 numbers, row-major), registration_translation (3),
// patches [{index, points, coverage, missing, correlation, erasures, z_score,
// p_value}].
nlohmann::json VerifyReportToJson(const VerifyReport& report);

// `v` as a JSON number, or null when it is NaN or infinite (JSON has neither).
nlohmann::json JsonNumber(double v);

// Parses `text` as a JSON object; kInvalidArgument when it is not one.
Result<nlohmann::json> ParseJsonObject(std::string_view text);

}  // namespace pointmark
