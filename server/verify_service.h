// VerifyService: tests a suspect cloud for an asset's watermark and records
// the result as a claim (the legal team's evidence). No gRPC here; the handler
// (grpc_services.h) streams the suspect in and the report out.
//
// Verify takes the request (VerifyRequestData) and the suspect file's bytes,
// and returns the report with the claim it recorded (VerifyOutcome): the
// claim id and time, the report as the claim stores it (report_json), and
// eigen_cache_used / notes, which say whether any patch's eigenvector-cache
// blob was missing or damaged and had to be recomputed (BasisCache; the cache
// row is then repaired with the claim). Errors:
//   kInvalidArgument     an empty asset id, p_threshold outside (0, 1), an
//                        unknown format, or a suspect that does not parse
//   kNotFound            no asset with that id
//   kFailedPrecondition  the asset's key version is disabled
//   kResourceExhausted   a suspect with more than ServiceOptions::max_points points
//   kDataLoss            the escrow is damaged: the original or the record is
//                        unreadable or does not parse, or a recomputed basis
//                        disagrees with the eigenvalues recorded at embedding
//   kCancelled, kDeadlineExceeded, kUnavailable  the call was cancelled, or its
//                        deadline passed or the limiter closed while waiting
//   kInternal            a bug, a storage failure, or an eigen solve that did
//                        not converge
// The claim, its audit entry and the repaired cache rows commit in one
// transaction, and only when Verify succeeds; a blob written for a repair
// that is then not recorded stays unreferenced for the escrow's GC.
//
// Ownership: the escrow and the limiter are not owned and must outlive the
// service. Thread safety: Verify may be called from many threads at once;
// each call holds one WorkLimiter slot while it parses and computes.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/extract/registration.h"
#include "core/io/cloud_format.h"
#include "core/watermark.h"
#include "server/basis_cache.h"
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
  struct Escrowed;  // what Verify reads from the escrow (verify_service.cc)

  Result<Escrowed> LoadEscrowed(const std::string& asset_id);
  // Rows Verify writes back with its claim: recomputed eigenvector-cache
  // blobs, and the registration features when they had to be derived.
  struct Repairs {
    std::vector<BasisRepair> bases;
    std::optional<std::string> features_blob;
  };
  Result<Repairs> Detect(const CallContext& call, const VerifyRequestData& request,
                         Escrowed escrowed, CloudFormat suspect_format, std::string suspect_bytes,
                         VerifyOutcome* out);
  Status RecordClaim(const CallContext& call, std::string_view suspect_name, const Repairs& repairs,
                     VerifyOutcome* out);

  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  ServiceOptions options_;
};

// The report as the claim records it (JSON object; NaN/inf become null).
std::string ReportToJson(const VerifyOutcome& outcome, std::string_view suspect_name);

}  // namespace pointmark::server
