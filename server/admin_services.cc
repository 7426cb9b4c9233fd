#include "server/admin_services.h"

#include <spdlog/spdlog.h>

#include <chrono>

#include "evidence/base64.h"
#include "evidence/ed25519.h"
#include "evidence/report_html.h"
#include "server/status_convert.h"

namespace pointmark::server {
namespace {

std::string KeyObject(const std::string& name, int64_t version) {
  return name + ":" + std::to_string(version);
}

// The audit caller of scheduled maintenance runs.
constexpr char kSystemCaller[] = "system";

std::string GcSummary(const storage::GcReport& r) {
  return "removed " + std::to_string(r.removed.size()) + " blobs " +
         std::to_string(r.removed_bytes) + " bytes " + std::to_string(r.removed_temp_files) +
         " temp files; kept " + std::to_string(r.kept_referenced) + " referenced " +
         std::to_string(r.kept_young) + " young";
}

}  // namespace

Result<int> CheckPageSize(int page_size, int max_page_size) {
  if (page_size < 0 || page_size > max_page_size) {
    return InvalidArgument("page_size must be in 0.." + std::to_string(max_page_size) + ", got " +
                           std::to_string(page_size));
  }
  return page_size;
}

// ---- AssetAdmin ----

Result<AssetView> AssetAdmin::Get(const CallContext& call, const std::string& asset_id) {
  if (asset_id.empty()) return InvalidArgument("asset_id is required");
  AssetView view;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(storage::Asset asset, tx.assets().Get(asset_id));
    PM_ASSIGN_OR_RETURN(view, LoadAssetView(tx, std::move(asset)));
    return tx.audit().Append({call.caller.token_id, "GetAsset", asset_id, "OK"}).status();
  }));
  return view;
}

Result<storage::Page<AssetView>> AssetAdmin::List(const CallContext& call, int page_size,
                                                  const std::string& page_token) {
  PM_RETURN_IF_ERROR(CheckPageSize(page_size, options_.max_page_size).status());
  storage::Page<AssetView> page;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    storage::ListAssetsOptions list;
    list.page_size = page_size;
    list.page_token = page_token;
    PM_ASSIGN_OR_RETURN(auto rows, tx.assets().List(list));
    for (storage::Asset& asset : rows.items) {
      PM_ASSIGN_OR_RETURN(AssetView view, LoadAssetView(tx, std::move(asset)));
      page.items.push_back(std::move(view));
    }
    page.next_page_token = rows.next_page_token;
    return tx.audit()
        .Append({call.caller.token_id, "ListAssets", "", "OK " + std::to_string(page.items.size())})
        .status();
  }));
  return page;
}

// ---- KeyAdmin ----

Result<storage::KeyVersionInfo> KeyAdmin::Create(const CallContext& call, const std::string& name) {
  PM_RETURN_IF_ERROR(storage::ValidateKeyName(name));
  storage::KeyVersionInfo info;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(info, tx.keys().Create(name));
    return tx.audit()
        .Append({call.caller.token_id, "CreateKey", KeyObject(info.name, info.version), "OK"})
        .status();
  }));
  return info;
}

Result<storage::KeyVersionInfo> KeyAdmin::Rotate(const CallContext& call, const std::string& name) {
  PM_RETURN_IF_ERROR(storage::ValidateKeyName(name));
  storage::KeyVersionInfo info;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(info, tx.keys().Rotate(name));
    return tx.audit()
        .Append({call.caller.token_id, "RotateKey", KeyObject(info.name, info.version), "OK"})
        .status();
  }));
  return info;
}

Result<storage::EvidenceKeyInfo> KeyAdmin::RotateEvidenceKey(const CallContext& call) {
  storage::EvidenceKeyInfo info;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(info, tx.evidence_keys().Rotate());
    return tx.audit()
        .Append({call.caller.token_id, "RotateEvidenceKey",
                 "evidence:" + std::to_string(info.version), "OK"})
        .status();
  }));
  return info;
}

Result<std::vector<storage::KeyVersionInfo>> KeyAdmin::List(const CallContext& call,
                                                            const std::string& name) {
  if (!name.empty()) PM_RETURN_IF_ERROR(storage::ValidateKeyName(name));
  std::vector<storage::KeyVersionInfo> versions;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(versions, tx.keys().List(name));
    return tx.audit().Append({call.caller.token_id, "ListKeys", name, "OK"}).status();
  }));
  return versions;
}

Result<storage::KeyVersionInfo> KeyAdmin::SetEnabled(const CallContext& call,
                                                     const std::string& name, int64_t version,
                                                     bool enabled) {
  PM_RETURN_IF_ERROR(storage::ValidateKeyName(name));
  if (version < 1)
    return InvalidArgument("version must be at least 1, got " + std::to_string(version));
  storage::KeyVersionInfo info;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    if (enabled) {
      PM_ASSIGN_OR_RETURN(info, tx.keys().Enable(name, version));
    } else {
      PM_ASSIGN_OR_RETURN(info, tx.keys().Disable(name, version));
    }
    return tx.audit()
        .Append({call.caller.token_id, enabled ? "EnableKeyVersion" : "DisableKeyVersion",
                 KeyObject(name, version), "OK"})
        .status();
  }));
  return info;
}

// ---- TokenAdmin ----

Result<storage::NewToken> TokenAdmin::Create(const CallContext& call, const std::string& name,
                                             const std::string& role_name) {
  PM_ASSIGN_OR_RETURN(storage::Role role, storage::ParseRole(role_name));
  // An unnamed token is labelled by its role.
  const std::string label = name.empty() ? role_name : name;
  if (label.size() > 128) {
    return InvalidArgument("token name must be at most 128 bytes, got " +
                           std::to_string(label.size()));
  }
  storage::NewToken token;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(token, tx.tokens().Create(label, role));
    return tx.audit()
        .Append({call.caller.token_id, "CreateToken", token.info.id,
                 "OK role " + std::string(storage::RoleName(role))})
        .status();
  }));
  return token;
}

Result<std::vector<storage::TokenInfo>> TokenAdmin::List(const CallContext& call) {
  std::vector<storage::TokenInfo> tokens;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(tokens, tx.tokens().List());
    return tx.audit().Append({call.caller.token_id, "ListTokens", "", "OK"}).status();
  }));
  return tokens;
}

Result<storage::TokenInfo> TokenAdmin::Revoke(const CallContext& call,
                                              const std::string& token_id) {
  if (token_id.empty()) return InvalidArgument("token_id is required");
  storage::TokenInfo info;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(info, tx.tokens().Revoke(token_id));
    return tx.audit().Append({call.caller.token_id, "RevokeToken", token_id, "OK"}).status();
  }));
  return info;
}

// ---- ClaimAdmin ----

Result<storage::Claim> ClaimAdmin::Get(const CallContext& call, const std::string& claim_id) {
  if (claim_id.empty()) return InvalidArgument("claim_id is required");
  storage::Claim claim;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(claim, tx.claims().Get(claim_id));
    return tx.audit().Append({call.caller.token_id, "GetClaim", claim_id, "OK"}).status();
  }));
  return claim;
}

Result<ClaimReportOutcome> ClaimAdmin::Report(const CallContext& call,
                                              const std::string& claim_id) {
  if (claim_id.empty()) return InvalidArgument("claim_id is required");
  storage::Claim claim;
  std::string public_key;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(claim, tx.claims().Get(claim_id));
    if (claim.evidence.has_value()) {
      PM_ASSIGN_OR_RETURN(storage::EvidenceKeyInfo key,
                          tx.evidence_keys().Get(claim.evidence->key_version));
      public_key = key.public_key;
    }
    return tx.audit().Append({call.caller.token_id, "GetClaimReport", claim_id, "OK"}).status();
  }));
  if (!claim.evidence.has_value()) {
    return FailedPrecondition("claim " + claim_id +
                              " was recorded before claims were signed (escrow schema v4): it "
                              "has no signed payload to report");
  }
  evidence::ReportSignature signature;
  signature.key_version = claim.evidence->key_version;
  signature.public_key_sha256 = evidence::Sha256Hex(public_key);
  signature.signature_base64 = evidence::Base64Encode(claim.evidence->signature);
  Result<std::string> html = evidence::RenderReportHtml(claim.evidence->payload, signature);
  if (!html.ok()) {
    return DataLoss("claim " + claim_id +
                    ": its stored payload does not render: " + html.status().message());
  }
  return ClaimReportOutcome{claim_id, std::move(*html), claim.evidence->key_version};
}

Result<std::vector<storage::EvidenceKeyInfo>> ClaimAdmin::EvidenceKeys(const CallContext& call) {
  std::vector<storage::EvidenceKeyInfo> keys;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(keys, tx.evidence_keys().List());
    return tx.audit().Append({call.caller.token_id, "ListEvidenceKeys", "", "OK"}).status();
  }));
  return keys;
}

Result<storage::Page<storage::Claim>> ClaimAdmin::List(const CallContext& call,
                                                       const ClaimQuery& query) {
  PM_RETURN_IF_ERROR(CheckPageSize(query.page_size, options_.max_page_size).status());
  storage::ListClaimsOptions options;
  options.page_size = query.page_size;
  options.page_token = query.page_token;
  if (!query.asset_id.empty()) options.asset_id = query.asset_id;
  options.from_us = query.since_us;
  options.to_us = query.until_us;
  if (!query.decision.empty()) {
    PM_ASSIGN_OR_RETURN(options.decision, storage::ParseDecision(query.decision));
  }
  storage::Page<storage::Claim> page;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(page, tx.claims().List(options));
    return tx.audit()
        .Append({call.caller.token_id, "ListClaims", query.asset_id,
                 "OK " + std::to_string(page.items.size())})
        .status();
  }));
  return page;
}

Result<storage::AuditVerification> ClaimAdmin::VerifyAuditLog(const CallContext& call,
                                                              std::string_view anchor) {
  std::optional<storage::AuditHead> expected;
  if (!anchor.empty()) {
    PM_ASSIGN_OR_RETURN(storage::AuditHead parsed, storage::ParseAuditAnchor(anchor));
    expected = std::move(parsed);
  }
  PM_ASSIGN_OR_RETURN(storage::AuditVerification verification, escrow_->VerifyAuditLog(expected));
  std::string result = verification.ok
                           ? "OK intact"
                           : "OK broken at seq " + std::to_string(verification.first_bad_seq);
  if (expected.has_value()) result += " anchor " + std::to_string(expected->seq);
  spdlog::info("audit log {}: head {}", verification.ok ? "intact" : "BROKEN",
               storage::FormatAuditAnchor(verification.head));
  Status appended = escrow_->AppendAudit({call.caller.token_id, "VerifyAuditLog", "", result});
  if (!appended.ok()) {
    // A broken chain is the answer the caller needs even when the check cannot
    // itself be recorded; an intact one that cannot be recorded fails closed.
    if (verification.ok) return appended;
    spdlog::error("could not audit VerifyAuditLog on a broken chain: {}", appended.ToString());
  }
  return verification;
}

// ---- MaintenanceAdmin ----

Result<GcOutcome> MaintenanceAdmin::CollectGarbage(const CallContext& call) {
  if (call.Cancelled()) return Cancelled("the call was cancelled before garbage collection began");
  return Run(call.caller.token_id, "rpc");
}

Result<GcOutcome> MaintenanceAdmin::CollectGarbageScheduled() {
  return Run(kSystemCaller, "periodic");
}

Result<GcOutcome> MaintenanceAdmin::Run(const std::string& caller, std::string_view trigger) {
  std::lock_guard<std::mutex> lock(run_mu_);
  const auto start = std::chrono::steady_clock::now();
  GcOutcome outcome;
  outcome.grace_us = gc_grace_us_;
  // Removing files cannot be rolled back, so the intent is committed first.
  Status status = escrow_->AppendAudit({caller, "CollectGarbage", "blobs", "STARTED"});
  if (status.ok()) {
    Result<storage::GcReport> report = escrow_->CollectGarbage();
    const std::string result = report.ok() ? "OK " + GcSummary(*report)
                                           : std::string(StatusCodeName(report.status().code())) +
                                                 " " + report.status().message();
    Status audited =
        escrow_->AppendAudit({caller, "CollectGarbage", "blobs", BoundMessage(result)});
    if (!report.ok()) {
      status = report.status();
    } else if (!audited.ok()) {
      status = Internal("garbage collection ran (" + GcSummary(*report) +
                        ") but its result could not be audited: " + audited.message());
    } else {
      outcome.report = std::move(report).value();
    }
  }
  outcome.duration_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();

  if (!status.ok()) {
    spdlog::error("gc trigger={} caller={} status={} duration_ms={:.1f} error=\"{}\"", trigger,
                  caller, StatusCodeName(status.code()), outcome.duration_ms,
                  BoundMessage(status.message(), 300));
    return status;
  }
  const storage::GcReport& r = outcome.report;
  for (const std::string& hash : r.removed) spdlog::debug("gc removed blob {}", hash);
  spdlog::info(
      "gc trigger={} caller={} status=OK duration_ms={:.1f} removed_blobs={} removed_bytes={} "
      "removed_temp_files={} kept_referenced={} kept_young={} grace_s={}",
      trigger, caller, outcome.duration_ms, r.removed.size(), r.removed_bytes, r.removed_temp_files,
      r.kept_referenced, r.kept_young, outcome.grace_us / 1000000);
  return outcome;
}

}  // namespace pointmark::server
