// TraceService: "whose copy leaked?". Given a suspect and any copy of a
// source, tests the suspect against every copy of that source (one per
// Embed, each with its own mark: docs/method.md, "One mark per copy") and
// records the result as one claim. No gRPC here; the handler streams the
// suspect in and the report out.
//
// Trace takes the request (the Verify header: the asset id names any copy)
// and the suspect's bytes, and under one WorkLimiter slot
//  1. registers and projects the suspect once, against the named copy's
//     escrow (VerifyService::CheckAssetSpectra): the copies of one source share
//     its original, patches and bases, so the chips s_j serve them all;
//  2. lists the source's copies (the assets whose original is the named
//     copy's: AssetStore::ListCopies) and detects each with its own key
//     version and nonce (core Detect). A copy made with other patching
//     parameters, or whose key version is disabled, is reported untested with
//     a note, and not counted;
//  3. corrects each tested copy's p-value for the N copies tested (Sidak,
//     1 - (1 - p)^N): a copy is present when its corrected p-value is at most
//     p_threshold, the trace when any copy is. Copies are reported most
//     significant first, then untested ones in escrow order.
//  4. records one claim, for the most significant copy (report_json: the
//     whole trace with "kind": "trace"), the named copy's cache repairs and
//     an audit entry "Trace".
// Errors: those of Verify (an unknown asset is kNotFound).
//
// Ownership: escrow, limiter and verify are not owned and must outlive the
// service. Thread safety: Trace may be called from many threads at once.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "server/call_context.h"
#include "server/service_options.h"
#include "server/verify_service.h"
#include "server/work_limiter.h"
#include "storage/escrow.h"

namespace pointmark::server {

// One copy of the source, as tested.
struct TracedCopy {
  std::string asset_id;
  std::string name;
  std::string recipient;
  std::string key_name;
  int64_t key_version = 0;
  bool tested = false;             // false: `note` says why
  bool present = false;            // p_value <= p_threshold
  double p_value = 1;              // corrected for the copies tested
  double log10_p_value = 0;        // finite when p_value underflows
  double p_value_uncorrected = 1;  // this copy's Verify p-value
  double c_hat = 0;
  double c_pooled = 0;
  std::string note;
};

struct TraceOutcome {
  std::string source;    // the source's original (hex SHA-256 of its bytes)
  std::string asset_id;  // the copy the request named
  bool present = false;  // some copy is
  double p_threshold = 1e-6;
  std::vector<TracedCopy> copies;  // present first (by p-value), then the rest
  int copies_tested = 0;           // N of the correction
  VerifyReport measured;           // registration and coverage (no key: no decision)
  bool eigen_cache_used = true;
  std::vector<std::string> notes;
  std::string claim_id;
  std::string suspect_sha256;
  int64_t suspect_points = 0;
  int64_t time_us = 0;
  std::string report_json;  // as recorded in the claim
  // The report's pictures, coloured by the most significant tested copy's
  // evidence (report/claim_views.h); none when no copy was tested.
  std::optional<nlohmann::json> views;
};

class TraceService {
 public:
  // Pointers are not owned and must outlive the service.
  TraceService(storage::Escrow* escrow, WorkLimiter* limiter, VerifyService* verify,
               ServiceOptions options);

  Result<TraceOutcome> Trace(const CallContext& call, const VerifyRequestData& request,
                             std::string bytes);

 private:
  // Returns the most significant tested copy's report (none: none tested).
  Result<std::optional<VerifyReport>> TestCopies(const AssetSpectra& extracted,
                                                 const VerifyRequestData& request,
                                                 TraceOutcome* out);
  Status RecordClaim(const CallContext& call, std::string_view suspect_name,
                     const AssetRepairs& repairs, TraceOutcome* out);

  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  VerifyService* verify_;
  ServiceOptions options_;
};

// The trace as its claim records it (JSON object, "kind": "trace").
std::string TraceReportToJson(const TraceOutcome& outcome, std::string_view suspect_name);

}  // namespace pointmark::server
