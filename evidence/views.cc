#include "evidence/views.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <string_view>

#include "evidence/base64.h"

namespace pointmark::evidence {
namespace {

using nlohmann::json;

constexpr double kQuantMax = 65535.0;
constexpr double kZLimit = 12.7;

uint16_t Quantize(double v, double lo, double hi) {
  const double extent = hi - lo;
  if (!(extent > 0)) return 0;  // zero extent (or an inverted box): one value
  double t = std::round((v - lo) / extent * kQuantMax);
  if (std::isnan(t)) t = 0;
  return static_cast<uint16_t>(std::clamp(t, 0.0, kQuantMax));
}

double Dequantize(uint16_t q, double lo, double hi) {
  const double extent = hi - lo;
  if (!(extent > 0)) return lo;
  return lo + q / kQuantMax * extent;
}

std::string EncodePoints(const std::vector<std::array<float, 3>>& points, const Views& views) {
  std::string raw;
  raw.reserve(points.size() * 6);
  for (const auto& p : points) {
    for (int axis = 0; axis < 3; ++axis) {
      const uint16_t q = Quantize(p[axis], views.bbox_min[axis], views.bbox_max[axis]);
      raw += static_cast<char>(q & 255);
      raw += static_cast<char>(q >> 8);
    }
  }
  return Base64Encode(raw);
}

Result<std::vector<std::array<float, 3>>> DecodePoints(const json& doc, const char* key,
                                                       const Views& box) {
  auto it = doc.find(key);
  if (it == doc.end()) return InvalidArgument(std::string(key) + " is missing");
  if (!it->is_string()) return InvalidArgument(std::string(key) + " must be a base64 string");
  PM_ASSIGN_OR_RETURN(std::string raw, Base64Decode(it->get_ref<const std::string&>(), key));
  if (raw.size() % 6 != 0) {
    return InvalidArgument(std::string(key) + ": " + std::to_string(raw.size()) +
                           " bytes is not a multiple of 6 (three uint16 per point)");
  }
  std::vector<std::array<float, 3>> points(raw.size() / 6);
  for (size_t i = 0; i < points.size(); ++i) {
    for (int axis = 0; axis < 3; ++axis) {
      const size_t at = i * 6 + static_cast<size_t>(axis) * 2;
      const uint16_t q = static_cast<uint16_t>(static_cast<uint8_t>(raw[at]) |
                                               (static_cast<uint8_t>(raw[at + 1]) << 8));
      points[i][axis] = static_cast<float>(Dequantize(q, box.bbox_min[axis], box.bbox_max[axis]));
    }
  }
  return points;
}

int8_t EncodeEvidence(const std::optional<float>& z) {
  if (!z.has_value() || std::isnan(*z)) return kNoPatch;
  const double clamped = std::clamp(static_cast<double>(*z), -kZLimit, kZLimit);
  return static_cast<int8_t>(std::lround(clamped * 10));
}

Status ReadBound(const json& doc, const char* key, std::array<double, 3>* out) {
  auto it = doc.find(key);
  if (it == doc.end()) return InvalidArgument(std::string(key) + " is missing");
  if (!it->is_array() || it->size() != 3) {
    return InvalidArgument(std::string(key) + " must be an array of 3 numbers");
  }
  for (size_t axis = 0; axis < 3; ++axis) {
    const json& v = (*it)[axis];
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      return InvalidArgument(std::string(key) + " must be an array of 3 finite numbers");
    }
    (*out)[axis] = v.get<double>();
  }
  return Status::Ok();
}

}  // namespace

Result<json> EncodeViews(const Views& views) {
  if (views.suspect_evidence.size() != views.suspect.size()) {
    return InvalidArgument("suspect_evidence has " + std::to_string(views.suspect_evidence.size()) +
                           " values for " + std::to_string(views.suspect.size()) +
                           " suspect points");
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (!std::isfinite(views.bbox_min[axis]) || !std::isfinite(views.bbox_max[axis])) {
      return InvalidArgument("views: the bounding box is not finite");
    }
  }
  std::string evidence;
  evidence.reserve(views.suspect_evidence.size());
  for (const auto& z : views.suspect_evidence) {
    evidence += static_cast<char>(EncodeEvidence(z));
  }
  return json{{"bbox_min", views.bbox_min},
              {"bbox_max", views.bbox_max},
              {"original", EncodePoints(views.original, views)},
              {"suspect", EncodePoints(views.suspect, views)},
              {"suspect_evidence", Base64Encode(evidence)}};
}

Result<Views> DecodeViews(const json& doc) {
  if (!doc.is_object()) return InvalidArgument("views must be a JSON object");
  Views views;
  PM_RETURN_IF_ERROR(ReadBound(doc, "bbox_min", &views.bbox_min));
  PM_RETURN_IF_ERROR(ReadBound(doc, "bbox_max", &views.bbox_max));
  PM_ASSIGN_OR_RETURN(views.original, DecodePoints(doc, "original", views));
  PM_ASSIGN_OR_RETURN(views.suspect, DecodePoints(doc, "suspect", views));
  auto it = doc.find("suspect_evidence");
  if (it == doc.end()) return InvalidArgument("suspect_evidence is missing");
  if (!it->is_string()) return InvalidArgument("suspect_evidence must be a base64 string");
  PM_ASSIGN_OR_RETURN(std::string raw,
                      Base64Decode(it->get_ref<const std::string&>(), "suspect_evidence"));
  if (raw.size() != views.suspect.size()) {
    return InvalidArgument("suspect_evidence has " + std::to_string(raw.size()) + " values for " +
                           std::to_string(views.suspect.size()) + " suspect points");
  }
  views.suspect_evidence.reserve(raw.size());
  for (char c : raw) {
    const auto e = static_cast<int8_t>(c);
    if (e == kNoPatch) {
      views.suspect_evidence.push_back(std::nullopt);
    } else {
      views.suspect_evidence.push_back(static_cast<float>(e / 10.0));
    }
  }
  return views;
}

std::vector<size_t> SampleIndices(size_t n, size_t max_points) {
  std::vector<size_t> out;
  if (n == 0 || max_points == 0) return out;
  const size_t stride = (n + max_points - 1) / max_points;  // ceil: never more than max_points
  out.reserve((n + stride - 1) / stride);
  for (size_t i = 0; i < n; i += stride) out.push_back(i);
  return out;
}

}  // namespace pointmark::evidence
