// Verification claims: one row per Verify, the legal team's evidence.
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"
#include "storage/pagination.h"

namespace pointmark::storage {

enum class Decision { kPresent, kAbsent };
std::string_view DecisionName(Decision d);  // "present" / "absent"
Result<Decision> ParseDecision(std::string_view name);

struct NewClaim {
  std::string asset_id;        // must exist
  std::string caller;          // token id of the caller
  std::string suspect_sha256;  // hex SHA-256 of the suspect's bytes
  Decision decision = Decision::kAbsent;
  double p_value = 1.0;             // in [0, 1]
  double c_hat = 0.0;               // the detector statistic (finite)
  std::string report_json = "{}";   // opaque
  std::string registration_method;  // e.g. "none", "icp"
};

// What the server's evidence key signed for a claim (schema v4; claims
// recorded before have none).
struct ClaimEvidence {
  std::string payload;    // canonical JSON (evidence/claim_payload.h)
  std::string signature;  // Ed25519, 64 raw bytes
  int64_t key_version = 0;
};

struct Claim : NewClaim {
  std::string id;  // "clm_" + 16 hex chars
  int64_t created_at_us = 0;
  std::optional<ClaimEvidence> evidence;
};

struct ListClaimsOptions {
  int page_size = 0;                    // see EffectivePageSize
  std::string page_token;               // "" for the first page
  std::optional<std::string> asset_id;  // exact match
  std::optional<int64_t> from_us;       // created_at_us >= from_us
  std::optional<int64_t> to_us;         // created_at_us < to_us
  std::optional<Decision> decision;
};

class ClaimStore {
 public:
  // Constructed by Escrow; pointers must outlive this.
  ClaimStore(Database* db, const Clock* clock);

  // kInvalidArgument for bad fields; kFailedPrecondition if the asset is unknown.
  Result<Claim> Record(const NewClaim& claim);
  Result<Claim> Get(std::string_view id);  // kNotFound
  // Sets the claim's signed payload, once: kNotFound for an unknown claim,
  // kFailedPrecondition when it has one already (evidence is never rewritten).
  Status AttachEvidence(std::string_view id, const ClaimEvidence& evidence);
  // Oldest first.
  Result<Page<Claim>> List(const ListClaimsOptions& options);

 private:
  Database* db_;
  const Clock* clock_;
};

}  // namespace pointmark::storage
