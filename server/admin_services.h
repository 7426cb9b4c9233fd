// The admin-side service classes: assets, keys, tokens, claims and the audit
// log. Each call is one escrow transaction that also appends its audit entry
// (reads included: revealing state is audited too), so a call whose audit
// entry cannot be written fails and changes nothing (fail closed).
//
// Authorization is not checked here (the handlers check the role table in
// roles.h before calling); the caller's token id is what the audit records.
//
// Thread safety: all classes may be used from many threads at once.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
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

 private:
  storage::Escrow* escrow_;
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
  Result<storage::AuditVerification> VerifyAuditLog(const CallContext& call);

 private:
  storage::Escrow* escrow_;
  ServiceOptions options_;
};

// Validates a page size against `max_page_size` (kInvalidArgument above it).
Result<int> CheckPageSize(int page_size, int max_page_size);

}  // namespace pointmark::server
