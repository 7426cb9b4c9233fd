// The admin-side service classes: assets, keys, tokens, claims, the audit
// log and blob garbage collection. Each call is one escrow transaction that
// also appends its audit entry (reads included: revealing state is audited
// too), so a call whose audit entry cannot be written fails and changes
// nothing (fail closed). Garbage collection removes files, which no
// transaction can roll back; MaintenanceAdmin says how it is audited.
//
// Authorization is not checked here (the handlers check the role table in
// roles.h before calling); the caller's token id is what the audit records.
//
// Thread safety: all classes may be used from many threads at once.
#pragma once

#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "server/asset_view.h"
#include "server/call_context.h"
#include "server/service_options.h"
#include "storage/escrow.h"

namespace pointmark::server {

class AssetAdmin {
 public:
  AssetAdmin(storage::Escrow* escrow, ServiceOptions options)
      : escrow_(escrow), options_(std::move(options)) {}

  Result<AssetView> Get(const CallContext& call, const std::string& asset_id);
  // page_size 0 = 50; at most ServiceOptions::max_page_size.
  Result<storage::Page<AssetView>> List(const CallContext& call, int page_size,
                                        const std::string& page_token);

 private:
  storage::Escrow* escrow_;
  ServiceOptions options_;
};

class KeyAdmin {
 public:
  explicit KeyAdmin(storage::Escrow* escrow) : escrow_(escrow) {}

  Result<storage::KeyVersionInfo> Create(const CallContext& call, const std::string& name);
  Result<storage::KeyVersionInfo> Rotate(const CallContext& call, const std::string& name);
  // Empty name: every key.
  Result<std::vector<storage::KeyVersionInfo>> List(const CallContext& call,
                                                    const std::string& name);
  // Disabling the primary is kFailedPrecondition (storage's rule: rotate first).
  Result<storage::KeyVersionInfo> SetEnabled(const CallContext& call, const std::string& name,
                                             int64_t version, bool enabled);
  // The next evidence key version, which signs new claims from then on.
  Result<storage::EvidenceKeyInfo> RotateEvidenceKey(const CallContext& call);

 private:
  storage::Escrow* escrow_;
};

// A claim's signed report (evidence/report_html.h), rendered from the payload
// the server signed when it recorded the claim.
struct ClaimReportOutcome {
  std::string claim_id;
  std::string html;
  int64_t key_version = 0;
};

class TokenAdmin {
 public:
  explicit TokenAdmin(storage::Escrow* escrow) : escrow_(escrow) {}

  // `role` is "pipeline", "legal" or "admin"; an empty `name` becomes the
  // role's name. The secret is in the result only.
  Result<storage::NewToken> Create(const CallContext& call, const std::string& name,
                                   const std::string& role);
  Result<std::vector<storage::TokenInfo>> List(const CallContext& call);
  Result<storage::TokenInfo> Revoke(const CallContext& call, const std::string& token_id);

 private:
  storage::Escrow* escrow_;
};

struct ClaimQuery {
  std::string asset_id;             // empty = any
  std::optional<int64_t> since_us;  // inclusive
  std::optional<int64_t> until_us;  // exclusive
  std::string decision;             // "", "present" or "absent"
  int page_size = 0;                // 0 = 50; at most ServiceOptions::max_page_size
  std::string page_token;
};

class ClaimAdmin {
 public:
  ClaimAdmin(storage::Escrow* escrow, ServiceOptions options)
      : escrow_(escrow), options_(std::move(options)) {}

  Result<storage::Claim> Get(const CallContext& call, const std::string& claim_id);
  Result<storage::Page<storage::Claim>> List(const CallContext& call, const ClaimQuery& query);
  // Checks the whole audit chain; the check itself is then audited. A broken
  // chain is a result (ok = false), not an error.
  // `anchor`: "" or "SEQ:HASH" (storage::ParseAuditAnchor). Logs the head.
  Result<storage::AuditVerification> VerifyAuditLog(const CallContext& call,
                                                    std::string_view anchor);
  // kNotFound for an unknown claim; kFailedPrecondition for one recorded
  // before claims were signed (schema v4), which has no payload to show.
  Result<ClaimReportOutcome> Report(const CallContext& call, const std::string& claim_id);
  // Every evidence key version, oldest first (public keys only).
  Result<std::vector<storage::EvidenceKeyInfo>> EvidenceKeys(const CallContext& call);

 private:
  storage::Escrow* escrow_;
  ServiceOptions options_;
};

// What one blob garbage collection did.
struct GcOutcome {
  storage::GcReport report;
  int64_t grace_us = 0;  // the grace period applied (the escrow's gc_grace_us)
  double duration_ms = 0;
};

// Blob garbage collection (storage::Escrow::CollectGarbage), on request (the
// CollectGarbage RPC) or on the server's schedule.
//
// Audit: a run first commits an entry with result "STARTED"; if that fails,
// nothing is removed (fail closed). After the run a second entry records the
// counts ("OK removed 2 blobs 5120 bytes 0 temp files; kept 14 referenced 1
// young") or the error. If the second entry cannot be written the call fails
// with kInternal naming the counts (the files are gone, and the STARTED entry
// records that a run happened). Runs are serialised; each logs one line:
//   gc trigger=rpc caller=tok_... status=OK duration_ms=3.1 removed_blobs=2
//   removed_bytes=5120 removed_temp_files=0 kept_referenced=14 kept_young=1 grace_s=86400
class MaintenanceAdmin {
 public:
  // `gc_grace_us` is the EscrowOptions::gc_grace_us the escrow was opened
  // with; it is only reported (the escrow applies it).
  MaintenanceAdmin(storage::Escrow* escrow, int64_t gc_grace_us)
      : escrow_(escrow), gc_grace_us_(gc_grace_us) {}

  // The RPC: audited under the caller's token id. A call already cancelled
  // when it starts is kCancelled and removes nothing; once removal has begun
  // it runs to the end.
  Result<GcOutcome> CollectGarbage(const CallContext& call);
  // The periodic run: audited as caller "system".
  Result<GcOutcome> CollectGarbageScheduled();

 private:
  Result<GcOutcome> Run(const std::string& caller, std::string_view trigger);

  storage::Escrow* escrow_;
  int64_t gc_grace_us_;
  std::mutex run_mu_;  // one run at a time, so the STARTED/result entries pair up
};

// Validates a page size against `max_page_size` (kInvalidArgument above it).
Result<int> CheckPageSize(int page_size, int max_page_size);

}  // namespace pointmark::server
