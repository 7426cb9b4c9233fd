// The JSON forms of watermark parameters and distortion kept in an asset row
// (storage treats them as opaque text). Keys are the field names of
// core/watermark.h; a reader ignores unknown keys and keeps the default for
// missing ones, so older rows stay readable when fields are added.
#pragma once

#include <string>

#include "core/status.h"
#include "core/watermark.h"

namespace pointmark::server {

std::string ParamsToJson(const WatermarkParams& params);
// kDataLoss for text that is not a JSON object of the right types (the row
// was written by us, so a bad one is corruption, not caller input).
Result<WatermarkParams> ParamsFromJson(const std::string& json);

std::string DistortionToJson(const Distortion& distortion);
Result<Distortion> DistortionFromJson(const std::string& json);

std::string_view PrngModeName(PrngMode mode);  // "keyed" / "paper"

}  // namespace pointmark::server
