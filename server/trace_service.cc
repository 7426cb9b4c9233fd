#include "server/trace_service.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <utility>

#include "core/extract/detection.h"
#include "core/io/cloud_io.h"
#include "core/report_json.h"
#include "server/asset_features.h"
#include "server/authenticator.h"
#include "server/claim_evidence.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

// The nonce of an asset row (hex), none for copies made before version-2
// records; kDataLoss for a value the schema should have refused.
Result<std::optional<CopyNonce>> RowNonce(const storage::Asset& asset) {
  if (!asset.copy_nonce) return std::optional<CopyNonce>();
  PM_ASSIGN_OR_RETURN(std::string raw, storage::HexDecode(*asset.copy_nonce));
  if (raw.size() != sizeof(CopyNonce)) {
    return DataLoss("asset " + asset.id + " has a copy nonce of " + std::to_string(raw.size()) +
                    " bytes");
  }
  CopyNonce nonce{};
  std::copy(raw.begin(), raw.end(), nonce.begin());
  return std::optional<CopyNonce>(nonce);
}

// Present copies first, by corrected p-value (log10, which does not
// underflow), then the tested absent ones by p-value, then the untested.
void SortCopies(std::vector<TracedCopy>* copies) {
  std::stable_sort(copies->begin(), copies->end(), [](const TracedCopy& a, const TracedCopy& b) {
    if (a.tested != b.tested) return a.tested;
    if (!a.tested) return false;
    return a.log10_p_value < b.log10_p_value;
  });
}

}  // namespace

std::string TraceReportToJson(const TraceOutcome& o, std::string_view suspect_name) {
  nlohmann::json copies = nlohmann::json::array();
  for (const TracedCopy& c : o.copies) {
    copies.push_back({{"asset_id", c.asset_id},
                      {"name", c.name},
                      {"recipient", c.recipient},
                      {"key_name", c.key_name},
                      {"key_version", c.key_version},
                      {"tested", c.tested},
                      {"decision", c.present ? "present" : "absent"},
                      {"p_value", JsonNumber(c.p_value)},
                      {"log10_p_value", JsonNumber(c.log10_p_value)},
                      {"p_value_uncorrected", JsonNumber(c.p_value_uncorrected)},
                      {"c_hat", JsonNumber(c.c_hat)},
                      {"c_pooled", JsonNumber(c.c_pooled)},
                      {"note", c.note}});
  }
  nlohmann::json measured = VerifyReportToJson(o.measured);
  // Key-dependent fields of the measurement mean nothing without a key.
  for (const char* key : {"decision", "p_value", "log10_p_value", "p_value_bound", "c_hat",
                          "c_pooled", "paper_rule_present", "combined_z", "patches_tested"}) {
    measured.erase(key);
  }
  // The wire's names (TraceReport), plus "kind", "suspect_name", "measured"
  // (the registration and coverage in the Verify schema) and "eigen_cache_used".
  return nlohmann::json{{"kind", "trace"},
                        {"decision", o.present ? "present" : "absent"},
                        {"source", o.source},
                        {"asset_id", o.asset_id},
                        {"copies", copies},
                        {"copies_tested", o.copies_tested},
                        {"p_threshold", o.p_threshold},
                        {"suspect_name", std::string(suspect_name)},
                        {"suspect_sha256", o.suspect_sha256},
                        {"registration", o.measured.registration},
                        {"registration_overlap", JsonNumber(o.measured.registration_overlap)},
                        {"registration_rms", JsonNumber(o.measured.registration_rms)},
                        {"measured", measured},
                        {"eigen_cache_used", o.eigen_cache_used},
                        {"notes", o.notes}}
      .dump();
}

TraceService::TraceService(storage::Escrow* escrow, WorkLimiter* limiter, VerifyService* verify,
                           ServiceOptions options)
    : escrow_(escrow), limiter_(limiter), verify_(verify), options_(std::move(options)) {}

Result<TraceOutcome> TraceService::Trace(const CallContext& call, const VerifyRequestData& request,
                                         std::string bytes) {
  if (request.asset_id.empty()) return InvalidArgument("asset_id is required");
  PM_ASSIGN_OR_RETURN(CloudFormat format, ResolveCloudFormat(request.format, request.name, bytes));
  TraceOutcome out;
  out.p_threshold = request.p_threshold;
  out.suspect_sha256 = storage::Sha256Hex(bytes);
  AssetRepairs repairs;
  {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                        limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
    PM_ASSIGN_OR_RETURN(CloudFile suspect,
                        ParseSuspect(call, std::move(bytes), format, options_.max_points));
    out.suspect_points = suspect.cloud().size();
    PM_ASSIGN_OR_RETURN(AssetSpectra extracted,
                        verify_->CheckAssetSpectra(call, request.asset_id, suspect.cloud(),
                                                   CheckOptionsOf(request)));
    out.asset_id = extracted.asset.id;
    out.source = extracted.asset.original_blob;
    out.measured = extracted.spectra.measured;
    out.eigen_cache_used = extracted.eigen_cache_used;
    out.notes = extracted.notes;
    call.Report("trace", 0);
    PM_ASSIGN_OR_RETURN(std::optional<VerifyReport> best, TestCopies(extracted, request, &out));
    if (best.has_value()) {
      // The pose is the extraction's; the evidence per patch, the best copy's.
      best->registration_linear = out.measured.registration_linear;
      best->registration_translation = out.measured.registration_translation;
      PM_ASSIGN_OR_RETURN(out.views, report::ViewsOf(extracted.sample, suspect.cloud(), *best));
    }
    call.Report("trace", 1);
    repairs = std::move(extracted.repairs);
  }
  if (call.Cancelled()) return Cancelled("cancelled before recording the claim");
  PM_RETURN_IF_ERROR(RecordClaim(call, request.name, repairs, &out));
  return out;
}

// Steps 2 and 3 of the header: every copy of the source, detected on the one
// extraction with its own key version and nonce, corrected for N.
Result<std::optional<VerifyReport>> TraceService::TestCopies(const AssetSpectra& extracted,
                                                             const VerifyRequestData& request,
                                                             TraceOutcome* out) {
  std::vector<storage::Asset> rows;
  std::map<std::pair<std::string, int64_t>, Result<storage::KeyMaterial>> keys;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(rows, tx.assets().ListCopies(extracted.asset.original_blob));
    for (const storage::Asset& row : rows) {
      auto id = std::make_pair(row.key_name, row.key_version);
      if (!keys.contains(id))
        keys.emplace(id, tx.keys().GetKeyMaterial(row.key_name, row.key_version));
    }
    return Status::Ok();
  }));
  VerifyOptions options;
  options.p_threshold = request.p_threshold;
  const WatermarkParams& named = extracted.record.params;
  std::vector<VerifyReport> reports(rows.size());
  out->copies.resize(rows.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    const storage::Asset& row = rows[i];
    TracedCopy& copy = out->copies[i];
    copy.asset_id = row.id;
    copy.name = row.name;
    copy.recipient = row.recipient;
    copy.key_name = row.key_name;
    copy.key_version = row.key_version;
    Result<WatermarkParams> params =
        ParamsFromJson(nlohmann::json::parse(row.params_json, nullptr, false));
    const Result<storage::KeyMaterial>& key = keys.at({row.key_name, row.key_version});
    Result<std::optional<CopyNonce>> nonce = RowNonce(row);
    if (!params.ok()) {
      copy.note = "not tested: its parameters do not parse: " + params.status().ToString();
    } else if (!params->SamePatchingAs(named)) {
      copy.note = "not tested: made with other patching parameters than " + extracted.asset.id +
                  " (bits, chip rate, u, patch size, k); trace it by its own id";
    } else if (!key.ok()) {
      copy.note = "not tested: " + key.status().ToString();
    } else if (!nonce.ok()) {
      copy.note = "not tested: " + nonce.status().ToString();
    } else {
      copy.tested = true;
      reports[i] =
          Detect(extracted.spectra, *params, extracted.record.frame, key->secret, *nonce, options);
    }
  }
  out->copies_tested = static_cast<int>(
      std::count_if(out->copies.begin(), out->copies.end(), [](auto& c) { return c.tested; }));
  for (size_t i = 0; i < rows.size(); ++i) {
    TracedCopy& copy = out->copies[i];
    if (!copy.tested) continue;
    const VerifyReport& r = reports[i];
    const CorrectedPValue corrected =
        SidakCorrection(r.p_value, r.log10_p_value, out->copies_tested);
    copy.p_value = corrected.p_value;
    copy.log10_p_value = corrected.log10_p_value;
    copy.p_value_uncorrected = r.p_value;
    copy.present = copy.p_value <= request.p_threshold;
    copy.c_hat = r.c_hat;
    copy.c_pooled = r.c_pooled;
    out->present = out->present || copy.present;
  }
  SortCopies(&out->copies);
  if (rows.size() == 1) {
    out->notes.push_back("the source has one copy (" + rows.front().id +
                         "): the trace is that copy's verification");
  }
  std::optional<VerifyReport> best;
  if (!out->copies.empty() && out->copies.front().tested) {
    for (size_t i = 0; i < rows.size(); ++i) {
      if (rows[i].id == out->copies.front().asset_id) best = reports[i];
    }
  }
  return best;
}

// One transaction: the claim for the most significant copy, the named copy's
// cache repairs and the audit entry.
Status TraceService::RecordClaim(const CallContext& call, std::string_view suspect_name,
                                 const AssetRepairs& repairs, TraceOutcome* out) {
  call.Report("store", 0);
  out->report_json = TraceReportToJson(*out, suspect_name);
  const TracedCopy* best =
      out->copies.empty() || !out->copies.front().tested ? nullptr : &out->copies.front();
  storage::NewClaim claim;
  claim.asset_id = best != nullptr ? best->asset_id : out->asset_id;
  claim.caller = call.caller.token_id;
  claim.suspect_sha256 = out->suspect_sha256;
  claim.decision = out->present ? storage::Decision::kPresent : storage::Decision::kAbsent;
  const double p = best != nullptr ? best->p_value : 1.0;
  claim.p_value = std::isfinite(p) ? std::clamp(p, 0.0, 1.0) : 1.0;
  claim.c_hat = best != nullptr && std::isfinite(best->c_hat) ? best->c_hat : 0.0;
  claim.report_json = out->report_json;
  claim.registration_method = out->measured.registration;
  int present = 0;
  for (const TracedCopy& c : out->copies) present += c.present;
  const std::string result = std::string("OK ") + (out->present ? "present" : "absent") +
                             " asset " + claim.asset_id + "; " + std::to_string(present) + " of " +
                             std::to_string(out->copies_tested) + " copies present";
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(RequireNotRevoked(tx, call.caller));  // no claim for a revoked token
    PM_ASSIGN_OR_RETURN(storage::Claim recorded, tx.claims().Record(claim));
    out->claim_id = recorded.id;
    out->time_us = recorded.created_at_us;
    PM_RETURN_IF_ERROR(
        RecordRepairs(tx, out->asset_id, repairs, options_.basis_cache_budget_bytes));
    PM_ASSIGN_OR_RETURN(storage::AuditEntry entry,
                        tx.audit().Append({call.caller.token_id, "Trace", recorded.id, result}));
    PM_ASSIGN_OR_RETURN(storage::Asset asset, tx.assets().Get(recorded.asset_id));
    return SignClaim(tx, {.kind = "trace",
                          .claim = &recorded,
                          .audit = &entry,
                          .asset = &asset,
                          .suspect_name = std::string(suspect_name),
                          .suspect_points = out->suspect_points,
                          .suspect_sha256 = out->suspect_sha256,
                          .p_threshold = out->p_threshold,
                          .result_json = out->report_json,
                          .views = out->views});
  }));
  call.Report("store", 1);
  return Status::Ok();
}

}  // namespace pointmark::server
