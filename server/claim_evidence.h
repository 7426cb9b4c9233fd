// A claim's evidence: the payload a report shows (evidence/claim_payload.h),
// built from the claim, its asset and its audit entry, and signed with the
// escrow's evidence key inside the claim's own transaction, so a claim never
// exists without its signature. Also the pictures' data (ViewsOf).
//
// Thread safety: plain functions; SignClaim uses the caller's Tx.
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"
#include "storage/escrow.h"

namespace pointmark::server {

// Points per picture (original, suspect): enough to show a shape, small
// enough to sign and embed (about 36 KB each, base64).
inline constexpr size_t kViewPoints = 3000;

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

// The pictures' data of a test: up to kViewPoints of the original and of the
// suspect mapped by the registration into the original's frame, each suspect
// point with the z-score of the original patch it falls in (nearest sampled
// original point). kInvalidArgument from EncodeViews only.
Result<nlohmann::json> ViewsOf(const PointCloud& original,
                               const std::vector<std::vector<int32_t>>& patches,
                               const PointCloud& suspect, const VerifyReport& report);

}  // namespace pointmark::server
