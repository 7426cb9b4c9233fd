// VerifyService: test a suspect cloud for an asset's watermark and record the
// result as a claim (the legal team's evidence).
//
// Verify, in order:
//  1. The asset row, its key version (a disabled version is
//     kFailedPrecondition, storage's rule) and its eigenvector-cache rows.
//  2. The escrowed original, the record (which keeps each patch's
//     eigenvalues, see SerializeRecordForEscrow) and each patch's cached
//     basis. A cache blob that is missing or corrupt (kNotFound / kDataLoss,
//     a basis that does not parse, or one whose shape or eigenvalues do not
//     fit the record) is recomputed with ComputePatchBasis, its eigenvalues
//     checked against the record's (relative 1e-6; kDataLoss on a mismatch), a
//     warning logged ("recomputing eigenvectors for asset X patch i") and a
//     note added; the repaired blob replaces the cache entry in the claim's
//     transaction. With a good cache no Laplacian or eigenvector is computed.
//     An unreadable original or record is kDataLoss (the escrow's fault).
//  3. Under a WorkLimiter slot: parse the suspect (max_points), core Verify.
//  4. One transaction: the claim row (with the full report as JSON) and its
//     audit entry.
//
// Thread safety: Verify may be called from many threads at once.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "core/extract/registration.h"
#include "core/watermark.h"
#include "server/call_context.h"
#include "server/service_options.h"
#include "server/work_limiter.h"
#include "storage/escrow.h"

namespace pointmark::server {

struct VerifyRequestData {
  std::string asset_id;
  std::string name;    // the suspect's name, recorded in the claim
  std::string format;  // empty = detect
  RegistrationMode registration = RegistrationMode::kAuto;
  std::vector<Correspondence> correspondences;
  double p_threshold = 1e-6;  // in (0, 1)
};

struct VerifyOutcome {
  VerifyReport report;
  double p_threshold = 1e-6;
  bool eigen_cache_used = true;  // false when any basis was recomputed
  std::vector<std::string> notes;
  std::string claim_id;
  std::string asset_id;
  std::string suspect_sha256;
  int64_t time_us = 0;      // when the claim was recorded
  std::string report_json;  // as recorded in the claim
};

class VerifyService {
 public:
  // Pointers are not owned and must outlive the service.
  VerifyService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options);

  Result<VerifyOutcome> Verify(const CallContext& call, const VerifyRequestData& request,
                               std::string bytes);

 private:
  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  ServiceOptions options_;
};

// The report as the claim records it (JSON object; NaN/inf become null).
std::string ReportToJson(const VerifyOutcome& outcome, std::string_view suspect_name);

}  // namespace pointmark::server
