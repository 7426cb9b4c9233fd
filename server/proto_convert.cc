#include "server/proto_convert.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "evidence/ed25519.h"
#include "storage/crypto.h"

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
  if (!in.prng().empty()) {
    Result<PrngMode> prng = ParsePrngMode(in.prng());
    if (!prng.ok()) return prng.status().WithContext("params.prng");
    p.prng = *prng;
  }
  p.colors = in.colors();
  if (in.color_strength() != 0) p.color_strength = in.color_strength();
  if (in.has_skip_null_space()) p.skip_null_space = in.skip_null_space();
  PM_RETURN_IF_ERROR(p.Validate());
  return p;
}

void ParamsToProto(const WatermarkParams& in, pb::WatermarkParams* out) {
  out->set_bits(static_cast<uint32_t>(in.bits));
  out->set_chip_rate(static_cast<uint32_t>(in.chip_rate));
  out->set_freq_usage(static_cast<uint32_t>(in.freq_usage));
  out->set_strength(in.strength);
  // Resolved like ParamsToJson: the patch size really used, never 0.
  out->set_patch_size(
      static_cast<uint32_t>(in.patch_size > 0 ? in.patch_size : in.min_patch_points()));
  out->set_neighbors(static_cast<uint32_t>(in.neighbors));
  out->set_prng(std::string(PrngModeName(in.prng)));
  out->set_colors(in.colors);
  out->set_color_strength(in.color_strength);
  out->set_skip_null_space(in.skip_null_space);
}

void DistortionToProto(const Distortion& in, pb::Distortion* out) {
  out->set_rms(in.rms);
  out->set_max(in.max);
  out->set_rms_fraction(in.rms_fraction);
  out->set_max_fraction(in.max_fraction);
  out->set_color_rms(in.color_rms);
}

void ProgressToProto(std::string_view stage, double fraction, std::string_view message,
                     pb::Progress* out) {
  out->set_stage(std::string(stage));
  out->set_fraction(std::clamp(fraction, 0.0, 1.0));
  out->set_message(std::string(message));
}

Result<int> PageSizeFromProto(uint32_t page_size) {
  if (page_size > 1'000'000) return InvalidArgument("page_size is out of range");
  return static_cast<int>(page_size);
}

namespace {

// Free-text fields are stored and echoed in claims and audit entries: bounded.
Status CheckLength(std::string_view field, const std::string& value, size_t max_bytes) {
  if (value.size() <= max_bytes) return Status::Ok();
  return InvalidArgument(std::string(field) + " must be at most " + std::to_string(max_bytes) +
                         " bytes, got " + std::to_string(value.size()));
}

// Recipients and external ids name people and uploads in listings, trace
// reports and audit entries: no control characters (a newline would forge a
// line of a printed report).
Status CheckPrintable(std::string_view field, const std::string& value) {
  for (size_t i = 0; i < value.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(value[i]);
    if (c < 0x20 || c == 0x7f) {
      return InvalidArgument(std::string(field) + " has a control character (byte " +
                             std::to_string(c) + ") at offset " + std::to_string(i));
    }
  }
  return Status::Ok();
}

}  // namespace

Result<EmbedRequestData> EmbedHeaderFromProto(const pb::EmbedHeader& in) {
  EmbedRequestData out;
  out.name = in.name();
  PM_RETURN_IF_ERROR(CheckLength("header.name", out.name, kMaxNameBytes));
  out.external_id = in.external_id();
  PM_RETURN_IF_ERROR(CheckLength("header.external_id", out.external_id, 256));
  out.recipient = in.recipient();
  PM_RETURN_IF_ERROR(CheckLength("header.recipient", out.recipient, 256));
  PM_RETURN_IF_ERROR(CheckPrintable("header.recipient", out.recipient));
  PM_RETURN_IF_ERROR(CheckPrintable("header.external_id", out.external_id));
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
  out->set_source_copy_id(in.source_copy_id);
  out->set_marked_size_bytes(in.marked_bytes.size());
  out->set_format(in.format);
}

Result<VerifyRequestData> VerifyHeaderFromProto(const pb::VerifyHeader& in) {
  VerifyRequestData out;
  out.asset_id = in.asset_id();
  if (out.asset_id.empty()) return InvalidArgument("header.asset_id is required");
  out.name = in.name();
  PM_RETURN_IF_ERROR(CheckLength("header.name", out.name, kMaxNameBytes));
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
  out->set_c_pooled(r.c_pooled);
  out->set_paper_rule_present(r.paper_rule_present);
  out->set_combined_z(r.combined_z);
  out->set_patches_tested(static_cast<uint32_t>(r.patches_tested));
  out->set_registration(r.registration);
  out->set_registration_rms(r.registration_rms);
  out->set_registration_overlap(r.registration_overlap);
  out->set_registration_budget_exhausted(r.registration_budget_exhausted);
  out->set_registration_note(r.registration_note);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out->add_registration_linear(r.registration_linear(i, j));
  }
  for (int i = 0; i < 3; ++i) out->add_registration_translation(r.registration_translation(i));
  out->set_colors_checked(r.colors_checked);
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

Result<IdentifyRequestData> IdentifyHeaderFromProto(const pb::IdentifyHeader& in) {
  IdentifyRequestData out;
  out.name = in.name();
  PM_RETURN_IF_ERROR(CheckLength("header.name", out.name, kMaxNameBytes));
  out.format = in.format();
  PM_RETURN_IF_ERROR(ResolveCloudFormat(out.format, "", "").status());
  if (in.top_k() > static_cast<uint32_t>(kMaxIdentifyTopK)) {
    return InvalidArgument("header.top_k must be at most " + std::to_string(kMaxIdentifyTopK) +
                           ", got " + std::to_string(in.top_k()));
  }
  if (in.top_k() != 0) out.top_k = static_cast<int>(in.top_k());
  if (in.p_threshold() != 0) out.p_threshold = in.p_threshold();
  if (!(out.p_threshold > 0 && out.p_threshold < 1)) {
    return InvalidArgument("header.p_threshold must be in (0, 1), got " +
                           std::to_string(in.p_threshold()));
  }
  return out;
}

void IdentifyReportToProto(const IdentifyOutcome& in, pb::IdentifyReport* out) {
  out->set_decision(in.present ? "present" : "absent");
  for (const IdentifiedCandidate& c : in.candidates) {
    pb::IdentifyCandidate* o = out->add_candidates();
    o->set_asset_id(c.asset_id);
    o->set_name(c.name);
    o->set_decision(c.present ? "present" : "absent");
    o->set_p_value(c.p_value);
    o->set_log10_p_value(c.log10_p_value);
    o->set_p_value_uncorrected(c.p_value_uncorrected);
    o->set_rank_score(c.rank_score);
    o->set_registration(c.report.registration);
    o->set_registration_overlap(c.report.registration_overlap);
    o->set_rank(static_cast<uint32_t>(c.rank));
    o->set_tested(c.tested);
    o->set_c_hat(c.report.c_hat);
    o->set_registration_budget_exhausted(c.report.registration_budget_exhausted);
    o->set_note(c.note);
  }
  out->set_assets_considered(static_cast<uint64_t>(in.assets_considered));
  out->set_claim_id(in.claim_id);
  out->set_suspect_sha256(in.suspect_sha256);
  TimestampFromMicros(in.time_us, out->mutable_time());
  for (const std::string& note : in.notes) out->add_notes(note);
  out->set_budget_exhausted(in.budget_exhausted);
  out->set_ranking_budget_exhausted(in.rank_stats.budget_exhausted);
  out->set_p_threshold(in.p_threshold);
  out->set_top_k(static_cast<uint32_t>(in.top_k));
}

void TraceReportToProto(const TraceOutcome& in, pb::TraceReport* out) {
  out->set_decision(in.present ? "present" : "absent");
  out->set_source(in.source);
  out->set_asset_id(in.asset_id);
  for (const TracedCopy& c : in.copies) {
    pb::TracedCopy* o = out->add_copies();
    o->set_asset_id(c.asset_id);
    o->set_recipient(c.recipient);
    o->set_decision(c.present ? "present" : "absent");
    o->set_p_value(c.p_value);
    o->set_log10_p_value(c.log10_p_value);
    o->set_p_value_uncorrected(c.p_value_uncorrected);
    o->set_c_hat(c.c_hat);
    o->set_c_pooled(c.c_pooled);
    o->set_tested(c.tested);
    o->set_note(c.note);
    o->set_name(c.name);
    o->set_key_name(c.key_name);
    o->set_key_version(c.key_version);
  }
  out->set_copies_tested(static_cast<uint32_t>(in.copies_tested));
  out->set_claim_id(in.claim_id);
  out->set_suspect_sha256(in.suspect_sha256);
  TimestampFromMicros(in.time_us, out->mutable_time());
  out->set_p_threshold(in.p_threshold);
  out->set_registration(in.measured.registration);
  out->set_registration_overlap(in.measured.registration_overlap);
  out->set_registration_rms(in.measured.registration_rms);
  for (const std::string& note : in.notes) out->add_notes(note);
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

void AssetPageToProto(const storage::Page<AssetView>& in, pb::ListAssetsResponse* out) {
  for (const AssetView& view : in.items) AssetToProto(view, out->add_assets());
  out->set_next_page_token(in.next_page_token);
}

void KeyVersionToProto(const storage::KeyVersionInfo& in, pb::KeyVersion* out) {
  out->set_name(in.name);
  out->set_version(static_cast<uint32_t>(in.version));
  out->set_primary(in.primary);
  out->set_enabled(in.state == storage::KeyState::kActive);
  TimestampFromMicros(in.created_at_us, out->mutable_created());
}

void KeyVersionsToProto(const std::vector<storage::KeyVersionInfo>& in, pb::ListKeysResponse* out) {
  for (const storage::KeyVersionInfo& v : in) KeyVersionToProto(v, out->add_versions());
}

void TokenToProto(const storage::TokenInfo& in, pb::Token* out) {
  out->set_token_id(in.id);
  out->set_name(in.name);
  out->set_role(std::string(storage::RoleName(in.role)));
  out->set_revoked(in.revoked_at_us.has_value());
  TimestampFromMicros(in.created_at_us, out->mutable_created());
}

void TokensToProto(const std::vector<storage::TokenInfo>& in, pb::ListTokensResponse* out) {
  for (const storage::TokenInfo& t : in) TokenToProto(t, out->add_tokens());
}

void NewTokenToProto(const storage::NewToken& in, pb::CreateTokenResponse* out) {
  TokenToProto(in.info, out->mutable_token());
  out->set_secret(in.token);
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
  out->set_signed_(in.evidence.has_value());
  if (in.evidence.has_value()) {
    out->set_evidence_key_version(static_cast<uint32_t>(in.evidence->key_version));
  }
  // The suspect's name lives in the recorded report (storage has no column).
  nlohmann::json report = nlohmann::json::parse(in.report_json, nullptr, false);
  if (report.is_object()) {
    auto it = report.find("suspect_name");
    if (it != report.end() && it->is_string()) out->set_suspect_name(it->get<std::string>());
  }
}

void ClaimReportToProto(const ClaimReportOutcome& in, pb::ClaimReport* out) {
  out->set_claim_id(in.claim_id);
  out->set_html(in.html);
  out->set_evidence_key_version(static_cast<uint32_t>(in.key_version));
}

void EvidenceKeyToProto(const storage::EvidenceKeyInfo& in, pb::EvidenceKey* out) {
  out->set_version(static_cast<uint32_t>(in.version));
  // A 32-byte key always has a PEM form; an empty field would say otherwise.
  Result<std::string> pem = evidence::Ed25519PublicKeyToPem(in.public_key);
  out->set_public_key_pem(pem.ok() ? *pem : "");
  out->set_public_key_sha256(evidence::Sha256Hex(in.public_key));
  TimestampFromMicros(in.created_at_us, out->mutable_created());
  out->set_primary(in.primary);
}

void EvidenceKeysToProto(const std::vector<storage::EvidenceKeyInfo>& in,
                         pb::ListEvidenceKeysResponse* out) {
  for (const storage::EvidenceKeyInfo& k : in) EvidenceKeyToProto(k, out->add_keys());
}

void ClaimPageToProto(const storage::Page<storage::Claim>& in, pb::ListClaimsResponse* out) {
  for (const storage::Claim& claim : in.items) ClaimToProto(claim, out->add_claims());
  out->set_next_page_token(in.next_page_token);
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
  PM_ASSIGN_OR_RETURN(q.page_size, PageSizeFromProto(in.page_size()));
  q.page_token = in.page_token();
  return q;
}

void AuditVerificationToProto(const storage::AuditVerification& in,
                              pb::VerifyAuditLogResponse* out) {
  out->set_ok(in.ok);
  out->set_entries(static_cast<uint64_t>(in.entries_checked));
  out->set_first_bad_seq(static_cast<uint64_t>(in.first_bad_seq));
  out->set_problem(in.reason);
  out->mutable_head()->set_seq(static_cast<uint64_t>(in.head.seq));
  out->mutable_head()->set_hash(storage::HexEncode(in.head.hash));
}

void GcOutcomeToProto(const GcOutcome& in, pb::CollectGarbageResponse* out) {
  out->set_removed_blobs(in.report.removed.size());
  out->set_removed_bytes(in.report.removed_bytes);
  out->set_removed_temp_files(in.report.removed_temp_files);
  out->set_kept_referenced(in.report.kept_referenced);
  out->set_kept_young(in.report.kept_young);
  out->set_grace_seconds(static_cast<uint64_t>(in.grace_us / 1000000));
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
