#include "server/asset_json.h"

#include <nlohmann/json.hpp>

namespace pointmark::server {
namespace {

using nlohmann::json;

Result<json> ParseObject(const std::string& text, std::string_view what) {
  json doc = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return DataLoss("stored " + std::string(what) + " is not a JSON object");
  }
  return doc;
}

// Reads doc[key] into *out when present and of type T's JSON kind.
template <typename T>
Status Read(const json& doc, const char* key, T* out, std::string_view what) {
  auto it = doc.find(key);
  if (it == doc.end()) return Status::Ok();
  bool type_ok = false;
  if constexpr (std::is_same_v<T, bool>) {
    type_ok = it->is_boolean();
  } else if constexpr (std::is_integral_v<T>) {
    type_ok = it->is_number_integer();
  } else if constexpr (std::is_floating_point_v<T>) {
    type_ok = it->is_number();
  } else {
    type_ok = it->is_string();
  }
  if (!type_ok) return DataLoss("stored " + std::string(what) + ": bad type for " + key);
  *out = it->get<T>();
  return Status::Ok();
}

}  // namespace

std::string_view PrngModeName(PrngMode mode) {
  return mode == PrngMode::kPaper ? "paper" : "keyed";
}

std::string ParamsToJson(const WatermarkParams& p) {
  json doc = {
      {"bits", p.bits},
      {"chip_rate", p.chip_rate},
      {"freq_usage", p.freq_usage},
      {"strength", p.strength},
      {"patch_size", p.patch_size},
      {"neighbors", p.neighbors},
      {"prng", std::string(PrngModeName(p.prng))},
      {"colors", p.colors},
      {"color_strength", p.color_strength},
      {"skip_null_space", p.skip_null_space},
  };
  return doc.dump();
}

Result<WatermarkParams> ParamsFromJson(const std::string& text) {
  PM_ASSIGN_OR_RETURN(json doc, ParseObject(text, "params"));
  WatermarkParams p;
  constexpr std::string_view kWhat = "params";
  PM_RETURN_IF_ERROR(Read(doc, "bits", &p.bits, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "chip_rate", &p.chip_rate, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "freq_usage", &p.freq_usage, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "strength", &p.strength, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "patch_size", &p.patch_size, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "neighbors", &p.neighbors, kWhat));
  std::string prng = "keyed";
  PM_RETURN_IF_ERROR(Read(doc, "prng", &prng, kWhat));
  if (prng != "keyed" && prng != "paper") return DataLoss("stored params: bad prng " + prng);
  p.prng = prng == "paper" ? PrngMode::kPaper : PrngMode::kKeyed;
  PM_RETURN_IF_ERROR(Read(doc, "colors", &p.colors, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "color_strength", &p.color_strength, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "skip_null_space", &p.skip_null_space, kWhat));
  return p;
}

std::string DistortionToJson(const Distortion& d) {
  json doc = {
      {"rms", d.rms},
      {"max", d.max},
      {"rms_fraction", d.rms_fraction},
      {"max_fraction", d.max_fraction},
      {"color_rms", d.color_rms},
  };
  return doc.dump();
}

Result<Distortion> DistortionFromJson(const std::string& text) {
  PM_ASSIGN_OR_RETURN(json doc, ParseObject(text, "distortion"));
  Distortion d;
  constexpr std::string_view kWhat = "distortion";
  PM_RETURN_IF_ERROR(Read(doc, "rms", &d.rms, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "max", &d.max, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "rms_fraction", &d.rms_fraction, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "max_fraction", &d.max_fraction, kWhat));
  PM_RETURN_IF_ERROR(Read(doc, "color_rms", &d.color_rms, kWhat));
  return d;
}

}  // namespace pointmark::server
