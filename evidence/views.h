// The pictures' data inside a claim payload: a bounded sample of the original
// and of the registered suspect, quantized so that the whole payload stays
// small enough to sign and embed (docs/evidence.md, "views").
//
// Encoding (all little-endian, then base64, RFC 4648 section 4, with padding):
//   original, suspect: uint16 triplets, q = round((v - bbox_min) /
//     (bbox_max - bbox_min) * 65535) per axis, clamped to [0, 65535]; an axis
//     of zero extent encodes as 0;
//   suspect_evidence: one int8 per suspect point, round(clamp(z, -12.7, 12.7)
//     * 10), the z-score of the original patch the point falls in, or -128
//     when it falls in no tested patch.
// Points keep the order they were given in. Pure functions; thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"

namespace pointmark::evidence {

inline constexpr int8_t kNoPatch = -128;

struct Views {
  std::array<double, 3> bbox_min{};  // the original's bounding box, its units
  std::array<double, 3> bbox_max{};
  std::vector<std::array<float, 3>> original;  // in the original's frame
  std::vector<std::array<float, 3>> suspect;   // registered into that frame
  // One per suspect point: its patch's z-score, or nullopt (no tested patch).
  std::vector<std::optional<float>> suspect_evidence;
};

// {"bbox_min": [3], "bbox_max": [3], "original": b64, "suspect": b64,
//  "suspect_evidence": b64}. kInvalidArgument when suspect_evidence and
// suspect differ in size or a bound is not finite.
Result<nlohmann::json> EncodeViews(const Views& views);
// The inverse, up to the quantization (1/65535 of the box per axis, 0.1 in
// z). kInvalidArgument naming the key for a missing key, bad base64, a byte
// count that is not a multiple of 6, or evidence of another length.
Result<Views> DecodeViews(const nlohmann::json& doc);

// At most `max_points` of `n` indices, evenly strided and deterministic
// (0, s, 2s, ...), so one input always gives one picture.
std::vector<size_t> SampleIndices(size_t n, size_t max_points);

}  // namespace pointmark::evidence
