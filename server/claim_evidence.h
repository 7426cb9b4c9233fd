// A claim's evidence: the payload a report shows (evidence/claim_payload.h),
// built from the claim, its asset and its audit entry, and signed with the
// escrow's evidence key inside the claim's own transaction, so a claim never
// exists without its signature. The pictures' data: report/claim_views.h.
//
// Thread safety: plain functions; SignClaim uses the caller's Tx.
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "storage/escrow.h"

namespace pointmark::server {

struct ClaimSubject {
  std::string kind;  // "verify", "identify", "trace"
  const storage::Claim* claim = nullptr;
  const storage::AuditEntry* audit = nullptr;  // the claim's entry
  const storage::Asset* asset = nullptr;       // null: identify found none
  std::string suspect_name;
  int64_t suspect_points = 0;
  std::string suspect_sha256;
  double p_threshold = 1e-6;
  std::string result_json;              // the claim's report JSON
  std::optional<nlohmann::json> views;  // EncodeViews, or none
};

// Builds the payload, signs it with the newest evidence key and attaches both
// to the claim. Errors: the evidence key's (kNotFound, kDataLoss) and storage's.
Status SignClaim(storage::Tx& tx, const ClaimSubject& subject);

}  // namespace pointmark::server
