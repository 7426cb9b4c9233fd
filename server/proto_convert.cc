#include "server/proto_convert.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace pointmark::server {

Result<WatermarkParams> ParamsFromProto(const pb::WatermarkParams& in) {
  WatermarkParams p;
  auto narrow = [](uint32_t v, const char* field) -> Result<int> {
    if (v > 1'000'000) {
      return InvalidArgument(std::string("params.") + field +
                             " is out of range: " + std::to_string(v));
    }
    return static_cast<int>(v);
  };
  if (in.bits() != 0) {
    PM_ASSIGN_OR_RETURN(p.bits, narrow(in.bits(), "bits"));
  }
  if (in.chip_rate() != 0) {
    PM_ASSIGN_OR_RETURN(p.chip_rate, narrow(in.chip_rate(), "chip_rate"));
  }
  if (in.freq_usage() != 0) {
    PM_ASSIGN_OR_RETURN(p.freq_usage, narrow(in.freq_usage(), "freq_usage"));
  }
  if (in.strength() != 0) {
    if (!std::isfinite(in.strength())) return InvalidArgument("params.strength must be finite");
    p.strength = in.strength();
  }
  if (in.patch_size() != 0) {
    PM_ASSIGN_OR_RETURN(p.patch_size, narrow(in.patch_size(), "patch_size"));
  }
  if (in.neighbors() != 0) {
    PM_ASSIGN_OR_RETURN(p.neighbors, narrow(in.neighbors(), "neighbors"));
  }
  if (in.prng() == "paper") {
    p.prng = PrngMode::kPaper;
  } else if (!in.prng().empty() && in.prng() != "keyed") {
    return InvalidArgument("params.prng must be 'keyed' or 'paper', got '" + in.prng() + "'");
  }
  p.colors = in.colors();
  PM_RETURN_IF_ERROR(p.Validate());
  return p;
}

void ParamsToProto(const WatermarkParams& in, pb::WatermarkParams* out) {
  out->set_bits(static_cast<uint32_t>(in.bits));
  out->set_chip_rate(static_cast<uint32_t>(in.chip_rate));
  out->set_freq_usage(static_cast<uint32_t>(in.freq_usage));
  out->set_strength(in.strength);
  out->set_patch_size(static_cast<uint32_t>(in.patch_size));
  out->set_neighbors(static_cast<uint32_t>(in.neighbors));
  out->set_prng(std::string(PrngModeName(in.prng)));
  out->set_colors(in.colors);
}

void DistortionToProto(const Distortion& in, pb::Distortion* out) {
  out->set_rms(in.rms);
  out->set_max(in.max);
  out->set_rms_fraction(in.rms_fraction);
  out->set_max_fraction(in.max_fraction);
  out->set_color_rms(in.color_rms);
}

Result<EmbedRequestData> EmbedHeaderFromProto(const pb::EmbedHeader& in) {
  EmbedRequestData out;
  out.name = in.name();
  out.external_id = in.external_id();
  if (out.external_id.size() > 256) {
    return InvalidArgument("external_id must be at most 256 bytes, got " +
                           std::to_string(out.external_id.size()));
  }
  out.recipient = in.recipient();
  PM_ASSIGN_OR_RETURN(out.params, ParamsFromProto(in.params()));
  out.format = in.format();
  // Check the format name now, before any data is uploaded.
  PM_RETURN_IF_ERROR(ResolveCloudFormat(out.format, "", "").status());
  out.key_name = in.key_name();
  return out;
}

void EmbedResultToProto(const EmbedOutcome& in, pb::EmbedResult* out) {
  const storage::Asset& a = in.asset.asset;
  out->set_asset_id(a.id);
  out->set_key_name(a.key_name);
  out->set_key_version(static_cast<uint32_t>(a.key_version));
  ParamsToProto(in.asset.params, out->mutable_params());
  DistortionToProto(in.asset.distortion, out->mutable_distortion());
  out->set_points(static_cast<uint64_t>(a.point_count));
  out->set_patches(static_cast<uint32_t>(in.asset.patches));
  out->set_reused(in.reused);
  out->set_marked_sha256(a.marked_blob);  // blobs are named by their SHA-256
  out->set_marked_size_bytes(in.marked_bytes.size());
  out->set_format(in.format);
}

Result<VerifyRequestData> VerifyHeaderFromProto(const pb::VerifyHeader& in) {
  VerifyRequestData out;
  out.asset_id = in.asset_id();
  if (out.asset_id.empty()) return InvalidArgument("header.asset_id is required");
  out.name = in.name();
  out.format = in.format();
  PM_RETURN_IF_ERROR(ResolveCloudFormat(out.format, "", "").status());
  PM_ASSIGN_OR_RETURN(out.registration, ParseRegistrationMode(in.registration()));
  for (int i = 0; i < in.correspondences_size(); ++i) {
    const pb::Correspondence& c = in.correspondences(i);
    if (c.original_size() != 3 || c.suspect_size() != 3) {
      return InvalidArgument("correspondence " + std::to_string(i) +
                             ": original and suspect need 3 numbers each, got " +
                             std::to_string(c.original_size()) + " and " +
                             std::to_string(c.suspect_size()));
    }
    Correspondence pair;
    for (int k = 0; k < 3; ++k) {
      pair.original[k] = c.original(k);
      pair.suspect[k] = c.suspect(k);
    }
    if (!pair.original.allFinite() || !pair.suspect.allFinite()) {
      return InvalidArgument("correspondence " + std::to_string(i) + " has a non-finite number");
    }
    out.correspondences.push_back(pair);
  }
  if (out.registration == RegistrationMode::kAffine && out.correspondences.size() < 4) {
    return InvalidArgument("affine registration needs at least 4 correspondences, got " +
                           std::to_string(out.correspondences.size()));
  }
  if (in.p_threshold() != 0) out.p_threshold = in.p_threshold();
  if (!(out.p_threshold > 0 && out.p_threshold < 1)) {
    return InvalidArgument("p_threshold must be in (0, 1), got " +
                           std::to_string(in.p_threshold()));
  }
  return out;
}

void VerifyReportToProto(const VerifyOutcome& in, pb::VerifyReport* out) {
  const VerifyReport& r = in.report;
  out->set_decision(r.present ? "present" : "absent");
  out->set_p_value(r.p_value);
  out->set_p_value_bound(r.p_value_bound);
  out->set_log10_p_value(r.log10_p_value);
  out->set_p_threshold(in.p_threshold);
  out->set_c_hat(r.c_hat);
  out->set_paper_rule_present(r.paper_rule_present);
  out->set_combined_z(r.combined_z);
  out->set_patches_tested(static_cast<uint32_t>(r.patches_tested));
  out->set_registration(r.registration);
  out->set_registration_rms(r.registration_rms);
  for (size_t i = 0; i < r.patches.size(); ++i) {
    const PatchReport& p = r.patches[i];
    pb::PatchReport* o = out->add_patches();
    o->set_index(static_cast<uint32_t>(i));
    o->set_points(static_cast<uint32_t>(p.points));
    o->set_coverage(p.coverage);
    o->set_missing(p.missing);
    o->set_correlation(p.correlation);
    o->set_erasures(static_cast<uint32_t>(p.erasures));
    o->set_z_score(p.z_score);
    o->set_p_value(p.p_value);
  }
  out->set_eigen_cache_used(in.eigen_cache_used);
  for (const std::string& note : in.notes) out->add_notes(note);
  out->set_claim_id(in.claim_id);
  out->set_asset_id(in.asset_id);
  out->set_suspect_sha256(in.suspect_sha256);
  TimestampFromMicros(in.time_us, out->mutable_time());
}

void AssetToProto(const AssetView& in, pb::Asset* out) {
  const storage::Asset& a = in.asset;
  out->set_asset_id(a.id);
  out->set_name(a.name);
  out->set_external_id(a.external_id.value_or(""));
  out->set_recipient(a.recipient);
  out->set_format(a.input_format);
  out->set_points(static_cast<uint64_t>(a.point_count));
  out->set_patches(static_cast<uint32_t>(in.patches));
  out->set_key_name(a.key_name);
  out->set_key_version(static_cast<uint32_t>(a.key_version));
  ParamsToProto(in.params, out->mutable_params());
  DistortionToProto(in.distortion, out->mutable_distortion());
  out->set_original_sha256(a.input_sha256);
  out->set_marked_sha256(a.marked_blob);
  TimestampFromMicros(a.created_at_us, out->mutable_created());
}

void KeyVersionToProto(const storage::KeyVersionInfo& in, pb::KeyVersion* out) {
  out->set_name(in.name);
  out->set_version(static_cast<uint32_t>(in.version));
  out->set_primary(in.primary);
  out->set_enabled(in.state == storage::KeyState::kActive);
  TimestampFromMicros(in.created_at_us, out->mutable_created());
}

void TokenToProto(const storage::TokenInfo& in, pb::Token* out) {
  out->set_token_id(in.id);
  out->set_name(in.name);
  out->set_role(std::string(storage::RoleName(in.role)));
  out->set_revoked(in.revoked_at_us.has_value());
  TimestampFromMicros(in.created_at_us, out->mutable_created());
}

void ClaimToProto(const storage::Claim& in, pb::Claim* out) {
  out->set_claim_id(in.id);
  out->set_asset_id(in.asset_id);
  TimestampFromMicros(in.created_at_us, out->mutable_time());
  out->set_caller(in.caller);
  out->set_suspect_sha256(in.suspect_sha256);
  out->set_decision(std::string(storage::DecisionName(in.decision)));
  out->set_p_value(in.p_value);
  out->set_c_hat(in.c_hat);
  out->set_registration(in.registration_method);
  out->set_report_json(in.report_json);
  // The suspect's name lives in the recorded report (storage has no column).
  nlohmann::json report = nlohmann::json::parse(in.report_json, nullptr, false);
  if (report.is_object()) {
    auto it = report.find("suspect_name");
    if (it != report.end() && it->is_string()) out->set_suspect_name(it->get<std::string>());
  }
}

Result<ClaimQuery> ClaimQueryFromProto(const pb::ListClaimsRequest& in) {
  ClaimQuery q;
  q.asset_id = in.asset_id();
  if (in.has_since()) {
    PM_ASSIGN_OR_RETURN(q.since_us, MicrosFromTimestamp(in.since()));
  }
  if (in.has_until()) {
    PM_ASSIGN_OR_RETURN(q.until_us, MicrosFromTimestamp(in.until()));
  }
  q.decision = in.decision();
  if (!q.decision.empty() && q.decision != "present" && q.decision != "absent") {
    return InvalidArgument("decision filter must be 'present', 'absent' or empty, got '" +
                           q.decision + "'");
  }
  if (in.page_size() > 1'000'000) return InvalidArgument("page_size is out of range");
  q.page_size = static_cast<int>(in.page_size());
  q.page_token = in.page_token();
  return q;
}

void TimestampFromMicros(int64_t us, google::protobuf::Timestamp* out) {
  int64_t seconds = us / 1'000'000;
  int64_t rem = us % 1'000'000;
  if (rem < 0) {
    rem += 1'000'000;
    --seconds;
  }
  out->set_seconds(seconds);
  out->set_nanos(static_cast<int32_t>(rem * 1000));
}

Result<int64_t> MicrosFromTimestamp(const google::protobuf::Timestamp& in) {
  if (in.seconds() < 0 || in.seconds() > 253402300799 || in.nanos() < 0 ||
      in.nanos() > 999'999'999) {
    return InvalidArgument("timestamp out of range (seconds " + std::to_string(in.seconds()) +
                           ", nanos " + std::to_string(in.nanos()) + ")");
  }
  return in.seconds() * 1'000'000 + in.nanos() / 1000;
}

}  // namespace pointmark::server
