#include "lab/report_json.h"

namespace pointmark::lab {

nlohmann::json ParamsToJson(const WatermarkParams& p) {
  return {{"bits", p.bits},
          {"chip_rate", p.chip_rate},
          {"freq_usage", p.freq_usage},
          {"strength", p.strength},
          {"patch_size", p.patch_size > 0 ? p.patch_size : p.min_patch_points()},
          {"neighbors", p.neighbors},
          {"prng", p.prng == PrngMode::kPaper ? "paper" : "keyed"},
          {"colors", p.colors},
          {"color_strength", p.color_strength},
          {"skip_null_space", p.skip_null_space}};
}

nlohmann::json DistortionToJson(const Distortion& d) {
  return {{"rms", d.rms},
          {"max", d.max},
          {"rms_fraction_of_diagonal", d.rms_fraction},
          {"max_fraction_of_diagonal", d.max_fraction},
          {"color_rms", d.color_rms}};
}

nlohmann::json ReportToJson(const VerifyReport& r) {
  nlohmann::json patches = nlohmann::json::array();
  for (size_t k = 0; k < r.patches.size(); ++k) {
    const PatchReport& p = r.patches[k];
    patches.push_back({{"index", k},
                       {"points", p.points},
                       {"coverage", p.coverage},
                       {"missing", p.missing},
                       {"correlation", p.correlation},
                       {"erasures", p.erasures},
                       {"z_score", p.z_score},
                       {"p_value", p.p_value}});
  }
  nlohmann::json linear = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    linear.push_back(
        {r.registration_linear(i, 0), r.registration_linear(i, 1), r.registration_linear(i, 2)});
  }
  return {{"decision", r.present ? "present" : "absent"},
          {"c_hat", r.c_hat},
          {"p_value", r.p_value},
          {"log10_p_value", r.log10_p_value},
          {"p_value_bound", r.p_value_bound},
          {"combined_z", r.combined_z},
          {"paper_rule_present", r.paper_rule_present},
          {"patches_tested", r.patches_tested},
          {"colors_checked", r.colors_checked},
          {"registration",
           {{"method", r.registration},
            {"rms", r.registration_rms},
            {"linear", linear},
            {"translation",
             {r.registration_translation.x(), r.registration_translation.y(),
              r.registration_translation.z()}}}},
          {"patches", patches}};
}

}  // namespace pointmark::lab
