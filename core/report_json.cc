#include "core/report_json.h"

#include <cmath>
#include <string>
#include <type_traits>

namespace pointmark {
namespace {

using nlohmann::json;

json Number(double v) { return JsonNumber(v); }

// Reads doc[key] into *out when present, refusing a value of another JSON kind.
template <typename T>
Status Read(const json& doc, const char* key, T* out) {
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
  if (!type_ok) return InvalidArgument(std::string("bad type for ") + key);
  *out = it->get<T>();
  return Status::Ok();
}

}  // namespace

json ParamsToJson(const WatermarkParams& p) {
  return {{"bits", p.bits},
          {"chip_rate", p.chip_rate},
          {"freq_usage", p.freq_usage},
          {"strength", p.strength},
          {"patch_size", p.patch_size > 0 ? p.patch_size : p.min_patch_points()},
          {"neighbors", p.neighbors},
          {"prng", std::string(PrngModeName(p.prng))},
          {"colors", p.colors},
          {"color_strength", p.color_strength},
          {"skip_null_space", p.skip_null_space}};
}

Result<WatermarkParams> ParamsFromJson(const json& doc) {
  if (!doc.is_object()) return InvalidArgument("params is not a JSON object");
  WatermarkParams p;
  PM_RETURN_IF_ERROR(Read(doc, "bits", &p.bits));
  PM_RETURN_IF_ERROR(Read(doc, "chip_rate", &p.chip_rate));
  PM_RETURN_IF_ERROR(Read(doc, "freq_usage", &p.freq_usage));
  PM_RETURN_IF_ERROR(Read(doc, "strength", &p.strength));
  PM_RETURN_IF_ERROR(Read(doc, "patch_size", &p.patch_size));
  PM_RETURN_IF_ERROR(Read(doc, "neighbors", &p.neighbors));
  std::string prng(PrngModeName(p.prng));
  PM_RETURN_IF_ERROR(Read(doc, "prng", &prng));
  PM_ASSIGN_OR_RETURN(p.prng, ParsePrngMode(prng));
  PM_RETURN_IF_ERROR(Read(doc, "colors", &p.colors));
  PM_RETURN_IF_ERROR(Read(doc, "color_strength", &p.color_strength));
  PM_RETURN_IF_ERROR(Read(doc, "skip_null_space", &p.skip_null_space));
  return p;
}

json DistortionToJson(const Distortion& d) {
  return {{"rms", Number(d.rms)},
          {"max", Number(d.max)},
          {"rms_fraction", Number(d.rms_fraction)},
          {"max_fraction", Number(d.max_fraction)},
          {"color_rms", Number(d.color_rms)}};
}

Result<Distortion> DistortionFromJson(const json& doc) {
  if (!doc.is_object()) return InvalidArgument("distortion is not a JSON object");
  Distortion d;
  PM_RETURN_IF_ERROR(Read(doc, "rms", &d.rms));
  PM_RETURN_IF_ERROR(Read(doc, "max", &d.max));
  PM_RETURN_IF_ERROR(Read(doc, "rms_fraction", &d.rms_fraction));
  PM_RETURN_IF_ERROR(Read(doc, "max_fraction", &d.max_fraction));
  PM_RETURN_IF_ERROR(Read(doc, "color_rms", &d.color_rms));
  return d;
}

json VerifyReportToJson(const VerifyReport& r) {
  json patches = json::array();
  for (size_t k = 0; k < r.patches.size(); ++k) {
    const PatchReport& p = r.patches[k];
    patches.push_back({{"index", k},
                       {"points", p.points},
                       {"coverage", Number(p.coverage)},
                       {"missing", p.missing},
                       {"correlation", Number(p.correlation)},
                       {"erasures", p.erasures},
                       {"z_score", Number(p.z_score)},
                       {"p_value", Number(p.p_value)}});
  }
  json linear = json::array();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) linear.push_back(Number(r.registration_linear(i, j)));
  }
  json translation = json::array();
  for (int i = 0; i < 3; ++i) translation.push_back(Number(r.registration_translation(i)));
  return {{"decision", r.present ? "present" : "absent"},
          {"p_value", Number(r.p_value)},
          {"log10_p_value", Number(r.log10_p_value)},
          {"p_value_bound", Number(r.p_value_bound)},
          {"c_hat", Number(r.c_hat)},
          {"c_pooled", Number(r.c_pooled)},
          {"paper_rule_present", r.paper_rule_present},
          {"combined_z", Number(r.combined_z)},
          {"patches_tested", r.patches_tested},
          {"colors_checked", r.colors_checked},
          {"registration", r.registration},
          {"registration_rms", Number(r.registration_rms)},
          {"registration_overlap", Number(r.registration_overlap)},
          {"registration_budget_exhausted", r.registration_budget_exhausted},
          {"registration_note", r.registration_note},
          {"registration_linear", linear},
          {"registration_translation", translation},
          {"patches", patches}};
}

json JsonNumber(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

Result<json> ParseJsonObject(std::string_view text) {
  json doc = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) return InvalidArgument("not a JSON object");
  return doc;
}

}  // namespace pointmark
