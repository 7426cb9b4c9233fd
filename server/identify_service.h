// IdentifyService: "identify the source". Given a suspect cloud and no asset
// id, finds which escrowed assets it may come from, tests the best few with
// their watermarks and records the result as one claim. No gRPC here; the
// handler (grpc_services.h) streams the suspect in and the report out.
//
// Identify takes the request (IdentifyRequestData) and the suspect file's
// bytes and
//  1. brings the index (core/identify/asset_index.h) up to date: every asset
//     of the escrow that the index does not hold yet is added from its
//     identify signature row. An asset without one (embedded before this
//     feature) or whose blob is unreadable, damaged or made with other
//     options gets its signature derived from the escrowed original, written
//     as a blob and recorded (DerivedKind::kIdentifySignature) with this
//     call's transaction, and a note says so. An asset that cannot be indexed
//     (a degenerate shape, an unreadable original) is named in the notes of
//     every call, never skipped silently. Only assets added since the last
//     call are read (the listing resumes at its last full page), so a call
//     that finds the index current costs one short read transaction; the
//     first call after a start loads every signature (about 150 KB each).
//  2. parses the suspect once and ranks the index by shape (the watermark
//     key plays no part): AssetIndex::Rank(suspect, max(top_k, 5)).
//  3. tests the best top_k candidates with the full method
//     (VerifyService::CheckAsset, side by side on the call's core threads):
//     first each candidate the ranking found a pose for, registered by that
//     pose alone (one ICP); only when none is present, the 2 best ranked
//     with the full registration search (blind to the pose; 0.5 s of global
//     search for a candidate without one). The others keep their pose test
//     or, without a pose, stay untested; a note says which. Each p-value is corrected
//     for 2N tests (N = the index size, up to two tests per asset; Sidak,
//     SidakCorrection in core/extract/detection.h); a candidate is present
//     when its corrected p-value is at most p_threshold, the report when any
//     candidate is.
//     Candidates are reported best first: present ones by corrected p-value,
//     then the rest in rank order.
//  4. records, in one transaction: one claim for the best candidate's asset
//     (report_json: the whole identify report with "kind": "identify"), the
//     derived signature rows, the candidates' cache repairs, and the audit
//     entry. With no candidate (an empty index, nothing alike, or a suspect
//     too degenerate to rank) the decision is "absent" with a note, no claim
//     is recorded (a claim names an asset) and the audit entry alone is.
//
// Errors:
//   kInvalidArgument     top_k outside 1..20, p_threshold outside (0, 1), an
//                        unknown format, or a suspect that does not parse
//   kResourceExhausted   a suspect with more than ServiceOptions::max_points points
//   kCancelled, kDeadlineExceeded, kUnavailable  the call was cancelled, or its
//                        deadline passed or the limiter closed while waiting
//   kInternal            a bug or a storage failure
// A candidate whose test fails (its key version is disabled, its escrow is
// damaged) is reported untested and absent, with a note naming the asset
// and the error; the other candidates are still tested. Signatures derived
// before a failure stay in the index and are recorded by the next call.
//
// Ownership: escrow, limiter and verify are not owned and must outlive the
// service. Thread safety: Identify may be called from many threads at once;
// each call holds one WorkLimiter slot while it computes. The index is
// guarded by a reader-writer lock (Rank shared, Add exclusive), and index
// updates by a mutex of their own, so two calls never derive one signature
// twice.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "base/status.h"
#include "core/extract/detection.h"
#include "core/geometry/point_cloud.h"
#include "core/identify/asset_index.h"
#include "core/watermark.h"
#include "server/call_context.h"
#include "server/service_options.h"
#include "server/verify_service.h"
#include "server/work_limiter.h"
#include "storage/escrow.h"

namespace pointmark::server {

inline constexpr int kDefaultIdentifyTopK = 5;
inline constexpr int kMaxIdentifyTopK = 20;

struct IdentifyRequestData {
  std::string name;                  // the suspect's name, recorded in the claim
  std::string format;                // empty = detect
  int top_k = kDefaultIdentifyTopK;  // candidates verified, 1..kMaxIdentifyTopK
  double p_threshold = 1e-6;         // on the corrected p-value, in (0, 1)
};

struct IdentifiedCandidate {
  std::string asset_id;
  std::string name;       // the asset's display name
  int rank = 0;           // position in the shape ranking, 1 = most alike
  double rank_score = 0;  // IdentifyCandidate::score (matches one pose explains)
  // The ranking's pose (suspect -> asset), the registration's first hypothesis.
  std::optional<AffineTransform> pose;
  // The watermark test ran; when false, `note` says why and the candidate is
  // absent with p-value 1.
  bool tested = false;
  std::string note;
  bool present = false;            // p_value <= p_threshold
  double p_value = 1;              // corrected for assets_considered
  double log10_p_value = 0;        // finite where p_value underflows to 0
  double p_value_uncorrected = 1;  // report.p_value
  VerifyReport report;             // the asset's Verify report (when tested)
  report::OriginalSample sample;   // the original's side of the report's pictures
  bool eigen_cache_used = true;
};

struct IdentifyOutcome {
  bool present = false;
  std::vector<IdentifiedCandidate> candidates;  // best first
  int64_t assets_considered = 0;                // N: the index size when ranked
  int top_k = kDefaultIdentifyTopK;
  double p_threshold = 1e-6;
  // The ranking or a candidate's global registration hit its time budget.
  bool budget_exhausted = false;
  std::vector<std::string> notes;
  std::string claim_id;  // empty when no claim was recorded (no candidate)
  std::string suspect_sha256;
  int64_t suspect_points = 0;
  int64_t time_us = 0;      // when the claim (or, without one, the audit entry) was recorded
  std::string report_json;  // as recorded in the claim
  RankStats rank_stats;     // what the ranking did
  // The report's pictures against the best candidate (none: it was not tested).
  std::optional<nlohmann::json> views;
};

class IdentifyService {
 public:
  // kInvalidArgument for index options out of range. `index_options.signature`
  // should be the options Embed used (ServerSignatureOptions); signatures made
  // with other neighbours or radius are derived again. Pointers are not owned
  // and must outlive the service.
  static Result<std::unique_ptr<IdentifyService>> Create(storage::Escrow* escrow,
                                                         WorkLimiter* limiter,
                                                         VerifyService* verify,
                                                         ServiceOptions options,
                                                         AssetIndexOptions index_options);
  // The server's index options: core's defaults on ServiceOptions::core_threads.
  static AssetIndexOptions DefaultIndexOptions(const ServiceOptions& options);

  Result<IdentifyOutcome> Identify(const CallContext& call, const IdentifyRequestData& request,
                                   std::string bytes);

  // Assets in the index now (those that could not be indexed are not counted).
  size_t indexed() const;

 private:
  // A signature derived by an index update and not recorded yet.
  struct PendingRow {
    std::string asset_id;
    std::string blob_hash;
    std::string note;  // reported by the call that records the row
  };
  // What an index update hands its call.
  struct Update {
    std::vector<std::string> notes;
    std::vector<PendingRow> rows;  // to record with the call's transaction
  };
  struct IndexedAsset {
    std::string id;
    std::string name;
  };
  // A candidate's rows to write back (VerifyService::CheckAsset's repairs).
  using CandidateRepairs = std::vector<std::pair<std::string, AssetRepairs>>;

  IdentifyService(storage::Escrow* escrow, WorkLimiter* limiter, VerifyService* verify,
                  ServiceOptions options, AssetIndexOptions index_options, AssetIndex index);

  Result<Update> UpdateIndex(const CallContext& call);
  Result<std::string> IndexAsset(const storage::Asset& asset,
                                 const std::optional<std::string>& signature_blob,
                                 std::optional<PendingRow>* row);
  Status AddToIndex(const storage::Asset& asset, AssetSignature signature);
  Status RankSuspect(const CallContext& call, const PointCloud& suspect, int top_k,
                     IdentifyOutcome* out);
  Result<CandidateRepairs> TestCandidates(const CallContext& call, const PointCloud& suspect,
                                          const IdentifyRequestData& request, IdentifyOutcome* out);
  Status Record(const CallContext& call, std::string_view suspect_name, const Update& update,
                const CandidateRepairs& repairs, IdentifyOutcome* out);

  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  VerifyService* verify_;
  ServiceOptions options_;
  AssetIndexOptions index_options_;

  // The index, and the assets behind its dense int64 ids (assets_[i] has
  // index id i). Rank holds index_mu_ shared, Add exclusive.
  mutable std::shared_mutex index_mu_;
  AssetIndex index_;
  std::vector<IndexedAsset> assets_;

  // Index updates, one at a time (update_mu_ is taken before index_mu_).
  std::mutex update_mu_;
  std::unordered_map<std::string, int64_t> index_of_;  // asset id -> index id
  std::map<std::string, std::string> not_indexed_;     // asset id -> why (noted every call)
  std::string resume_token_;         // the listing resumes here: the start of its last partial page
  std::vector<PendingRow> pending_;  // derived rows not recorded yet
};

// The identify report as the claim records it: the IdentifyReport's fields
// under their wire names (minus claim_id and time, which the claim row holds)
// plus "kind": "identify", "suspect_name", and per candidate its Verify
// report as "verify_report" (whose decision and p-value are the asset's own,
// not corrected for the assets considered). NaN/inf become null.
std::string IdentifyReportToJson(const IdentifyOutcome& outcome, std::string_view suspect_name);

}  // namespace pointmark::server
