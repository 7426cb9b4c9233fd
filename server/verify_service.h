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
// service. Thread safety: Verify and CheckAsset may be called from many
// threads at once; each Verify holds one WorkLimiter slot while it parses and
// computes (CheckAsset runs in its caller's slot).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "core/extract/registration.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_format.h"
#include "core/watermark.h"
#include "report/claim_views.h"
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
  storage::Asset asset;     // the asset row tested
  int64_t suspect_points = 0;
  std::optional<nlohmann::json> views;  // the report's pictures (claim_evidence.h)
};

// How CheckAsset tests a suspect (VerifyRequestData without the asset and
// the suspect's name and format).
struct CheckOptions {
  RegistrationMode registration = RegistrationMode::kAuto;
  std::vector<Correspondence> correspondences;
  double p_threshold = 1e-6;  // in (0, 1); decides report.present
  // Threads core Verify uses; 0 = ServiceOptions::core_threads.
  int threads = 0;
  // Register by this pose alone (suspect -> original), from identify's ranking.
  std::optional<AffineTransform> registration_hint;
  // The global registration's time budget; 0 = VerifyOptions' default.
  double registration_budget_seconds = 0;
};

// Rows a test of one asset writes back with the caller's claim: recomputed
// eigenvector-cache blobs, and the registration features when they had to be
// derived (RecordRepairs).
struct AssetRepairs {
  std::vector<BasisRepair> bases;
  std::optional<std::string> features_blob;
};

// What CheckAsset found for one escrowed asset; nothing is recorded yet.
struct AssetCheck {
  storage::Asset asset;  // the asset row
  VerifyReport report;
  report::OriginalSample sample;   // the original's side of the report's pictures
  bool eigen_cache_used = true;    // false when any basis was recomputed
  std::vector<std::string> notes;  // cache repairs, derived features
  AssetRepairs repairs;
};

// What CheckAssetSpectra measured on a suspect against one escrowed asset,
// before any key: every copy of the asset's original with the same patching
// can be detected on it (core Detect). Nothing is recorded yet.
struct AssetSpectra {
  storage::Asset asset;  // the asset row named
  EmbedRecord record;    // its record, without bases (frame, params, patches)
  SuspectSpectra spectra;
  report::OriginalSample sample;  // the original's side of the report's pictures
  bool eigen_cache_used = true;
  std::vector<std::string> notes;
  AssetRepairs repairs;
  storage::KeyMaterial key;  // the named asset's key version (its Verify's)
};

// The CheckOptions of a Verify request (Verify, Trace).
CheckOptions CheckOptionsOf(const VerifyRequestData& request);

// Writes `repairs` of `asset_id` in `tx` (the caller's claim transaction),
// then, unless the cache is off (budget 0), marks the asset's cache used and
// applies the budget (FitBasisCacheBudget).
Status RecordRepairs(storage::Tx& tx, std::string_view asset_id, const AssetRepairs& repairs,
                     int64_t cache_budget_bytes);

class VerifyService {
 public:
  // Pointers are not owned and must outlive the service.
  VerifyService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options);

  Result<VerifyOutcome> Verify(const CallContext& call, const VerifyRequestData& request,
                               std::string bytes);

  // The core of Verify for an already parsed suspect and one asset: loads the
  // escrowed asset (row, key, record, original, cached bases, registration
  // features) and runs core Verify, without taking a WorkLimiter slot (the
  // caller holds one) and without recording anything: the caller records its
  // claim and `repairs` (RecordRepairs) in one transaction. Lets a caller
  // test one parsed suspect against several assets (IdentifyService). Errors
  // as Verify's, except those of the suspect's bytes; kInvalidArgument for
  // p_threshold outside (0, 1).
  Result<AssetCheck> CheckAsset(const CallContext& call, const std::string& asset_id,
                                const PointCloud& suspect, const CheckOptions& options);

  // CheckAsset's steps up to the key (registration, projection, per-patch
  // chips: core ExtractSpectra), for tests of many copies on one extraction
  // (TraceService). Same errors as CheckAsset; the caller holds a slot.
  Result<AssetSpectra> CheckAssetSpectra(const CallContext& call, const std::string& asset_id,
                                         const PointCloud& suspect, const CheckOptions& options);

 private:
  struct Escrowed;  // what Verify reads from the escrow (verify_service.cc)

  Result<Escrowed> LoadEscrowed(const std::string& asset_id);
  static AssetCheck DetectOwnMark(AssetSpectra extracted, double p_threshold);
  Result<AssetSpectra> Extract(const CallContext& call, const CheckOptions& options,
                               Escrowed escrowed, const PointCloud& original,
                               const PointCloud& suspect);
  Status RecordClaim(const CallContext& call, std::string_view suspect_name,
                     const AssetRepairs& repairs, VerifyOutcome* out);

  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  ServiceOptions options_;
};

// The report as the claim records it (JSON object; NaN/inf become null).
std::string ReportToJson(const VerifyOutcome& outcome, std::string_view suspect_name);

}  // namespace pointmark::server
