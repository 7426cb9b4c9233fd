// Claim payloads for the evidence tests (test_payloads.h).
#include "test_payloads.h"

#include <cmath>

#include "evidence/claim_payload.h"
#include "evidence/views.h"

namespace pointmark::evidence::test_payloads {

using nlohmann::json;

double PatchZ(bool present, int k) {
  if (present) return 4.5 + (k * 7 % 9) * 0.75;  // 4.5 .. 10.5: strong, uneven evidence
  return 1.3 * std::sin(k * 2.3 + 0.4);          // what noise looks like
}

json PatchesJson(bool present) {
  json patches = json::array();
  for (int k = kPatches - 1; k >= 0; --k) {  // reversed: the page must sort by index
    const double z = PatchZ(present, k);
    patches.push_back({{"index", k},
                       {"points", 400 + 13 * k},
                       {"coverage", 0.35 + 0.02 * k},
                       {"missing", false},  // VerifyReportToJson: a bool
                       {"correlation", present ? 0.95 - 0.005 * k : 0.5 + 0.01 * (k % 5)},
                       {"erasures", k % 3},
                       {"z_score", z},
                       {"p_value", 0.5 * std::erfc(z / std::sqrt(2.0))}});
  }
  return patches;
}

double CombinedZ(bool present) {
  double sum = 0;
  for (int k = 0; k < kPatches; ++k) sum += PatchZ(present, k);
  return sum / std::sqrt(static_cast<double>(kPatches));
}

json VerifyReportJson(bool present) {
  const double p = present ? 3.2e-41 : 0.62;
  return {
      {"decision", present ? "present" : "absent"},
      {"p_value", p},
      {"log10_p_value", std::log10(p)},
      {"p_value_bound", present ? 4.1e-19 : 1.0},
      {"c_hat", present ? 0.9375 : 0.625},
      {"c_pooled", present ? 1.0 : 0.5625},
      {"paper_rule_present", present},
      {"combined_z", CombinedZ(present)},
      {"patches_tested", kPatches},
      {"colors_checked", false},
      {"registration", "pca+icp"},
      {"registration_rms", 0.00123},
      {"registration_overlap", 0.87},
      {"registration_budget_exhausted", false},
      {"registration_note", ""},
      {"registration_linear", {0.998, -0.052, 0.0031, 0.052, 0.998, -0.0007, -0.0031, 0.0009, 1.0}},
      {"registration_translation", {0.5, -0.25, 1.125}},
      {"patches", PatchesJson(present)}};
}

// An upright torus of 2000 points; the suspect is a crop of it with each point's
// evidence the z of its patch (patches are sectors around the axis).
json ViewsJson(bool present) {
  constexpr double kPi = 3.14159265358979323846;
  Views v;
  for (int i = 0; i < 50; ++i) {
    for (int j = 0; j < 40; ++j) {
      const double u = 2 * kPi * i / 50, w = 2 * kPi * j / 40;
      const float x = static_cast<float>((1 + 0.35 * std::cos(w)) * std::cos(u));
      const float y = static_cast<float>((1 + 0.35 * std::cos(w)) * std::sin(u));
      const float z = static_cast<float>(0.35 * std::sin(w));
      v.original.push_back({x, y, z});
      if (i >= 36) continue;  // cropped away
      v.suspect.push_back({x + 0.004f * ((i + j) % 3 - 1), y, z});
      const int patch = i * kPatches / 50;
      if (j % 10 == 3) {
        v.suspect_evidence.push_back(std::nullopt);  // fell in no tested patch
      } else {
        v.suspect_evidence.push_back(static_cast<float>(PatchZ(present, patch)));
      }
    }
  }
  v.bbox_min = {-1.35, -1.35, -0.35};
  v.bbox_max = {1.35, 1.35, 0.35};
  return *EncodeViews(v);
}

json AssetJson() {
  return {{"id", "ast_7c9e2b"},
          {"name", "bunny scan.ply"},
          {"recipient", "alice"},
          {"original_sha256", kOriginalSha},
          {"marked_sha256", kMarkedSha},
          {"original_points", 35947},
          {"key_name", "owner-key"},
          {"key_version", 2},
          {"params",
           {{"bits", 16},
            {"chip_rate", 3},
            {"freq_usage", 0.5},
            {"strength", 0.001},
            {"patch_size", 500},
            {"neighbors", 10},
            {"prng", "mt19937"},
            {"colors", false},
            {"color_strength", 0.0},
            {"skip_null_space", true}}}};
}

json Envelope(const std::string& kind, bool present, json asset, json result, json views) {
  return {{"format", "pointmark.claim.v1"},
          {"signed", true},
          {"claim",
           {{"id", "clm_000184"},
            {"kind", kind},
            {"created_at", "2026-12-18T14:20:00.123456Z"},
            {"caller", "tok_legal_3"},
            {"issuer", "pointmark-server"},
            {"audit", {{"seq", kAuditSeq}, {"hash", kAuditHash}}},
            {"evidence_key", {{"version", 3}, {"public_key_sha256", kKeySha}}}}},
          {"decision", present ? "present" : "absent"},
          {"p_threshold", 1e-6},
          {"asset", std::move(asset)},
          {"suspect", {{"name", "leaked.ply"}, {"sha256", kSuspectSha}, {"points", 25000}}},
          {"result", std::move(result)},
          {"views", std::move(views)}};
}

json PresentVerifyPayload() {
  return Envelope("verify", true, AssetJson(), VerifyReportJson(true), ViewsJson(true));
}

json AbsentVerifyPayload() {
  return Envelope("verify", false, AssetJson(), VerifyReportJson(false), ViewsJson(false));
}

json UnsignedLabPayload() {
  json doc = PresentVerifyPayload();
  doc["signed"] = false;
  doc["claim"]["caller"] = "";
  doc["claim"]["issuer"] = "pointmark-lab";
  doc["claim"]["audit"] = nullptr;
  doc["claim"]["evidence_key"] = nullptr;
  return doc;
}

json CopyJson(const std::string& recipient, bool present, bool tested) {
  json c = {{"asset_id", "ast_copy_" + recipient},
            {"name", "scan." + recipient + ".ply"},
            {"recipient", recipient},
            {"key_name", "owner-key"},
            {"key_version", 2},
            {"tested", tested},
            {"decision", present ? "present" : "absent"},
            {"p_value", present ? 1.5e-30 : 0.81},
            {"log10_p_value", present ? std::log10(1.5e-30) : std::log10(0.81)},
            {"p_value_uncorrected", present ? 5e-31 : 0.4},
            {"c_hat", present ? 0.94 : 0.56},
            {"c_pooled", present ? 1.0 : 0.5},
            {"note", tested ? "" : "no eigen cache for this copy"}};
  if (!tested) c["p_value"] = c["log10_p_value"] = c["c_hat"] = nullptr;
  return c;
}

json TracePayload(bool present) {
  json measured = VerifyReportJson(true);
  for (const char* key : {"decision", "p_value", "log10_p_value", "p_value_bound", "c_hat",
                          "c_pooled", "paper_rule_present", "combined_z", "patches_tested"}) {
    measured.erase(key);
  }
  json copies = json::array();
  copies.push_back(CopyJson("bob", present, true));
  copies.push_back(CopyJson("alice", false, true));
  copies.push_back(CopyJson("carol", false, false));
  json result = {{"kind", "trace"},
                 {"decision", present ? "present" : "absent"},
                 {"source", "blob_src"},
                 {"asset_id", "ast_7c9e2b"},
                 {"copies", copies},
                 {"copies_tested", 2},
                 {"p_threshold", 1e-6},
                 {"suspect_name", "leaked.ply"},
                 {"suspect_sha256", kSuspectSha},
                 {"registration", "pca+icp"},
                 {"registration_overlap", 0.87},
                 {"registration_rms", 0.0021},
                 {"measured", measured},
                 {"eigen_cache_used", true},
                 {"notes", {"carol's copy has no eigen cache"}}};
  json asset = AssetJson();
  asset["recipient"] = "";
  return Envelope("trace", present, asset, result, ViewsJson(present));
}

json CandidateJson(const std::string& name, int rank, bool present, bool tested) {
  json c = {{"asset_id", "ast_" + name},
            {"name", name + ".ply"},
            {"decision", present ? "present" : "absent"},
            {"p_value", present ? 2.2e-35 : 0.9},
            {"log10_p_value", present ? std::log10(2.2e-35) : std::log10(0.9)},
            {"p_value_uncorrected", present ? 2e-36 : 0.3},
            {"rank_score", 0.9 - 0.1 * rank},
            {"registration", "pca+icp"},
            {"registration_overlap", 0.8},
            {"rank", rank},
            {"tested", tested},
            {"c_hat", present ? 0.93 : 0.6},
            {"registration_budget_exhausted", false},
            {"note", ""}};
  if (tested) c["verify_report"] = VerifyReportJson(present);
  return c;
}

json IdentifyPayload(bool present) {
  json candidates = json::array();
  candidates.push_back(CandidateJson("dragon", 1, present, true));
  candidates.push_back(CandidateJson("armadillo", 2, false, false));
  json result = {{"kind", "identify"},
                 {"decision", present ? "present" : "absent"},
                 {"candidates", candidates},
                 {"assets_considered", 12},
                 {"suspect_name", "found.ply"},
                 {"suspect_sha256", kSuspectSha},
                 {"notes", json::array()},
                 {"budget_exhausted", false},
                 {"ranking_budget_exhausted", false},
                 {"p_threshold", 1e-6},
                 {"top_k", 2}};
  json asset = nullptr;
  if (present) {
    asset = AssetJson();
    asset["id"] = "ast_dragon";
    asset["name"] = "dragon.ply";
  }
  return Envelope("identify", present, asset, result, ViewsJson(present));
}

ReportSignature TestSignature() {
  ReportSignature sig;
  sig.key_version = 3;
  sig.public_key_sha256 = kKeySha;
  sig.signature_base64 =
      "q83vEjRWeJq83vEjRWeJq83vEjRWeJq83vEjRWeJq83vEjRWeJq83vEjRWeJq83vEjRWeJq83vEjRWeJq8"
      "3vEjRWeJ==";
  return sig;
}

}  // namespace pointmark::evidence::test_payloads
