#include "server/verify_service.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/io/cloud_io.h"
#include "core/record_io.h"
#include "core/report_json.h"
#include "server/asset_features.h"
#include "server/authenticator.h"
#include "server/claim_evidence.h"
#include "storage/crypto.h"

namespace pointmark::server {

// What Verify reads from the escrow before the heavy step.
struct VerifyService::Escrowed {
  storage::Asset asset;
  storage::KeyMaterial key;                     // the asset's key version
  std::vector<storage::PatchCacheEntry> cache;  // its eigenvector-cache rows
  std::optional<std::string> features_blob;     // its registration features, if derived yet
  std::string original_bytes;                   // the escrowed original file
  EmbedRecord record;                           // as escrowed: bases hold the eigenvalues only
};

namespace {

// The request checks Verify makes itself (VerifyHeaderFromProto makes them
// too): kInvalidArgument for an empty asset id or p_threshold outside (0, 1).
Status CheckRequest(const VerifyRequestData& request) {
  if (request.asset_id.empty()) return InvalidArgument("asset_id is required");
  if (!(request.p_threshold > 0 && request.p_threshold < 1)) {
    return InvalidArgument("p_threshold must be in (0, 1), got " +
                           std::to_string(request.p_threshold));
  }
  return Status::Ok();
}

// The claim row of `out` (its report_json already set), recorded for `caller`.
storage::NewClaim ClaimOf(const VerifyOutcome& out, const std::string& caller) {
  storage::NewClaim claim;
  claim.asset_id = out.asset_id;
  claim.caller = caller;
  claim.suspect_sha256 = out.suspect_sha256;
  claim.decision = out.report.present ? storage::Decision::kPresent : storage::Decision::kAbsent;
  claim.p_value =
      std::isfinite(out.report.p_value) ? std::clamp(out.report.p_value, 0.0, 1.0) : 1.0;
  claim.c_hat = std::isfinite(out.report.c_hat) ? out.report.c_hat : 0.0;
  claim.report_json = out.report_json;
  claim.registration_method = out.report.registration;
  return claim;
}

}  // namespace

std::string ReportToJson(const VerifyOutcome& o, std::string_view suspect_name) {
  nlohmann::json doc = VerifyReportToJson(o.report);
  doc["asset_id"] = o.asset_id;
  doc["suspect_name"] = std::string(suspect_name);
  doc["suspect_sha256"] = o.suspect_sha256;
  doc["p_threshold"] = o.p_threshold;
  doc["eigen_cache_used"] = o.eigen_cache_used;
  doc["notes"] = o.notes;
  return doc.dump();
}

CheckOptions CheckOptionsOf(const VerifyRequestData& request) {
  CheckOptions options;
  options.registration = request.registration;
  options.correspondences = request.correspondences;
  options.p_threshold = request.p_threshold;
  return options;
}

Status RecordRepairs(storage::Tx& tx, std::string_view asset_id, const AssetRepairs& repairs,
                     int64_t cache_budget_bytes) {
  for (const BasisRepair& repair : repairs.bases) {
    PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(asset_id, static_cast<int64_t>(repair.patch),
                                                 repair.blob_hash, repair.bytes));
  }
  if (cache_budget_bytes != 0) {
    PM_RETURN_IF_ERROR(FitBasisCacheBudget(tx, std::string(asset_id), cache_budget_bytes));
  }
  if (repairs.features_blob) {
    PM_RETURN_IF_ERROR(tx.assets().PutDerived(asset_id, storage::DerivedKind::kRegistrationFeatures,
                                              *repairs.features_blob));
  }
  return Status::Ok();
}

VerifyService::VerifyService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options)
    : escrow_(escrow), limiter_(limiter), options_(std::move(options)) {}

Result<VerifyOutcome> VerifyService::Verify(const CallContext& call,
                                            const VerifyRequestData& request, std::string bytes) {
  PM_RETURN_IF_ERROR(CheckRequest(request));
  PM_ASSIGN_OR_RETURN(CloudFormat suspect_format,
                      ResolveCloudFormat(request.format, request.name, bytes));
  VerifyOutcome out;
  out.p_threshold = request.p_threshold;
  out.suspect_sha256 = storage::Sha256Hex(bytes);
  AssetRepairs repairs;
  {
    // Under a WorkLimiter slot: read the escrowed original and record (so
    // that calls queued for a slot hold only their upload), parse the
    // original and the suspect (at most max_points), then the method.
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                        limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
    PM_ASSIGN_OR_RETURN(Escrowed escrowed, LoadEscrowed(request.asset_id));
    out.asset_id = escrowed.asset.id;
    PM_ASSIGN_OR_RETURN(CloudFile original,
                        ParseOriginal(escrowed.asset, std::move(escrowed.original_bytes)));
    PM_ASSIGN_OR_RETURN(CloudFile suspect,
                        ParseSuspect(call, std::move(bytes), suspect_format, options_.max_points));
    PM_ASSIGN_OR_RETURN(AssetSpectra extracted,
                        Extract(call, CheckOptionsOf(request), std::move(escrowed),
                                original.cloud(), suspect.cloud()));
    AssetCheck check = DetectOwnMark(std::move(extracted), request.p_threshold);
    PM_ASSIGN_OR_RETURN(out.views, report::ViewsOf(check.sample, suspect.cloud(), check.report));
    out.suspect_points = suspect.cloud().size();
    out.asset = check.asset;
    out.report = std::move(check.report);
    out.notes = std::move(check.notes);
    out.eigen_cache_used = check.eigen_cache_used;
    repairs = std::move(check.repairs);
  }
  if (call.Cancelled()) return Cancelled("cancelled before recording the claim");
  PM_RETURN_IF_ERROR(RecordClaim(call, request.name, repairs, &out));
  return out;
}

Result<AssetCheck> VerifyService::CheckAsset(const CallContext& call, const std::string& asset_id,
                                             const PointCloud& suspect,
                                             const CheckOptions& options) {
  PM_ASSIGN_OR_RETURN(AssetSpectra extracted, CheckAssetSpectra(call, asset_id, suspect, options));
  return DetectOwnMark(std::move(extracted), options.p_threshold);
}

// The asset row, its key version (disabled: kFailedPrecondition, storage's
// rule) and its cache rows in one read transaction, then the escrowed original
// and record (unreadable, or a record that does not parse: kDataLoss).
Result<VerifyService::Escrowed> VerifyService::LoadEscrowed(const std::string& asset_id) {
  Escrowed e;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(e.asset, tx.assets().Get(asset_id));
    PM_ASSIGN_OR_RETURN(e.key, tx.keys().GetKeyMaterial(e.asset.key_name, e.asset.key_version));
    PM_ASSIGN_OR_RETURN(e.cache, tx.assets().ListPatchCache(e.asset.id));
    PM_ASSIGN_OR_RETURN(
        e.features_blob,
        tx.assets().GetDerived(e.asset.id, storage::DerivedKind::kRegistrationFeatures));
    return Status::Ok();
  }));
  storage::BlobStore& blobs = escrow_->blobs();
  PM_ASSIGN_OR_RETURN(e.original_bytes,
                      ReadEscrowedBlob(blobs, e.asset, e.asset.original_blob, "original"));
  PM_ASSIGN_OR_RETURN(std::string record_bytes,
                      ReadEscrowedBlob(blobs, e.asset, e.asset.record_blob, "record"));
  Result<EmbedRecord> record = ParseRecord(record_bytes);
  if (!record.ok()) {
    return DataLoss("escrowed record of asset " + e.asset.id +
                    " does not parse: " + record.status().ToString());
  }
  e.record = std::move(record).value();
  return e;
}

Result<AssetSpectra> VerifyService::CheckAssetSpectra(const CallContext& call,
                                                      const std::string& asset_id,
                                                      const PointCloud& suspect,
                                                      const CheckOptions& options) {
  if (!(options.p_threshold > 0 && options.p_threshold < 1)) {
    return InvalidArgument("p_threshold must be in (0, 1), got " +
                           std::to_string(options.p_threshold));
  }
  PM_ASSIGN_OR_RETURN(Escrowed escrowed, LoadEscrowed(asset_id));
  PM_ASSIGN_OR_RETURN(CloudFile original,
                      ParseOriginal(escrowed.asset, std::move(escrowed.original_bytes)));
  return Extract(call, options, std::move(escrowed), original.cloud(), suspect);
}

// Extraction steps 4-5 with the asset's own key version and nonce: its Verify.
AssetCheck VerifyService::DetectOwnMark(AssetSpectra extracted, double p_threshold) {
  VerifyOptions options;
  options.p_threshold = p_threshold;
  AssetCheck out;
  out.report = pointmark::Detect(extracted.spectra, extracted.record.params, extracted.record.frame,
                                 extracted.key.secret, extracted.record.copy_nonce, options);
  out.notes = std::move(extracted.notes);
  out.repairs = std::move(extracted.repairs);
  out.eigen_cache_used = extracted.eigen_cache_used;
  out.asset = std::move(extracted.asset);
  out.sample = std::move(extracted.sample);
  return out;
}

// Extraction steps 1-3 of `suspect` against the escrowed asset, with each
// patch's basis from the BasisCache, one basis per worker in memory at a time.
Result<AssetSpectra> VerifyService::Extract(const CallContext& call, const CheckOptions& request,
                                            Escrowed escrowed, const PointCloud& original,
                                            const PointCloud& suspect) {
  AssetSpectra out;
  EmbedRecord& record = escrowed.record;
  BasisCache cache(&escrow_->blobs(), escrowed.asset.id, &original, &record, escrowed.cache,
                   /*store_recomputed=*/options_.basis_cache_budget_bytes != 0);
  record.bases.clear();  // empty: core Verify then asks basis_source
  VerifyOptions options;
  options.registration = request.registration;
  options.correspondences = request.correspondences;
  options.p_threshold = request.p_threshold;
  options.threads = request.threads > 0 ? request.threads : options_.core_threads;
  options.registration_hint = request.registration_hint;
  if (request.registration_budget_seconds > 0)
    options.registration_budget_seconds = request.registration_budget_seconds;
  options.basis_source = [&cache](size_t patch) { return cache.Get(patch); };
  std::vector<std::string> feature_notes;
  std::optional<LoadedFeatures> features;
  // Read for the global registration's descriptors, and for the original's
  // own-surface reference, which every registration mode uses.
  {
    PM_ASSIGN_OR_RETURN(features, LoadRegistrationFeatures(escrow_->blobs(), escrowed.features_blob,
                                                           original, options.threads));
    options.original_features = &features->features;
    out.repairs.features_blob = features->new_blob;
    if (!features->note.empty()) feature_notes.push_back(features->note);
  }
  Progress progress{
      .report = [&](std::string_view stage, double f) { call.Report(stage, f); },
      .cancelled = [&] { return call.Cancelled(); },
  };
  PM_ASSIGN_OR_RETURN(out.spectra,
                      pointmark::ExtractSpectra(original, record, suspect, options, progress));
  out.sample = report::SampleOriginal(original, record.patches);
  out.notes = cache.Notes();
  out.notes.insert(out.notes.end(), feature_notes.begin(), feature_notes.end());
  out.repairs.bases = cache.Repairs();
  out.eigen_cache_used = cache.Notes().empty();  // no patch was recomputed
  out.asset = std::move(escrowed.asset);
  out.key = std::move(escrowed.key);
  out.record = std::move(record);
  return out;
}

// One transaction: the claim row (with the report as JSON, also set in
// out->report_json), the repaired cache rows and the claim's audit entry.
// Sets out->claim_id and out->time_us.
Status VerifyService::RecordClaim(const CallContext& call, std::string_view suspect_name,
                                  const AssetRepairs& repairs, VerifyOutcome* out) {
  call.Report("store", 0);
  out->report_json = ReportToJson(*out, suspect_name);
  const storage::NewClaim claim = ClaimOf(*out, call.caller.token_id);
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(RequireNotRevoked(tx, call.caller));  // no claim for a revoked token
    PM_ASSIGN_OR_RETURN(storage::Claim recorded, tx.claims().Record(claim));
    out->claim_id = recorded.id;
    out->time_us = recorded.created_at_us;
    PM_RETURN_IF_ERROR(
        RecordRepairs(tx, out->asset_id, repairs, options_.basis_cache_budget_bytes));
    PM_ASSIGN_OR_RETURN(
        storage::AuditEntry entry,
        tx.audit().Append({call.caller.token_id, "Verify", recorded.id,
                           std::string("OK ") + std::string(storage::DecisionName(claim.decision)) +
                               " asset " + out->asset_id}));
    return SignClaim(tx, {.kind = "verify",
                          .claim = &recorded,
                          .audit = &entry,
                          .asset = &out->asset,
                          .suspect_name = std::string(suspect_name),
                          .suspect_points = out->suspect_points,
                          .suspect_sha256 = out->suspect_sha256,
                          .p_threshold = out->p_threshold,
                          .result_json = out->report_json,
                          .views = out->views});
  }));
  call.Report("store", 1);
  return Status::Ok();
}

}  // namespace pointmark::server
