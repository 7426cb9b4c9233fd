#include "server/verify_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>

#include "core/io/cloud_io.h"
#include "core/record_io.h"
#include "core/report_json.h"
#include "server/embed_service.h"
#include "storage/crypto.h"

namespace pointmark::server {
namespace {

// Relative tolerance between recomputed and recorded eigenvalues.
constexpr double kEigenvalueTolerance = 1e-6;

Status CheckEigenvalues(const Eigen::VectorXd& recomputed, const Eigen::VectorXd& recorded,
                        size_t patch) {
  if (recomputed.size() != recorded.size()) {
    return DataLoss("patch " + std::to_string(patch) + ": recomputed basis has " +
                    std::to_string(recomputed.size()) + " eigenvalues, the record " +
                    std::to_string(recorded.size()));
  }
  for (Eigen::Index j = 0; j < recorded.size(); ++j) {
    double a = recomputed[j], b = recorded[j];
    double scale = std::max({std::abs(a), std::abs(b), 1e-12});
    if (!(std::abs(a - b) <= kEigenvalueTolerance * scale)) {
      return DataLoss("patch " + std::to_string(patch) + ": recomputed eigenvalue " +
                      std::to_string(j) + " is " + std::to_string(a) + ", the record holds " +
                      std::to_string(b) + " (relative tolerance 1e-6)");
    }
  }
  return Status::Ok();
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

VerifyService::VerifyService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options)
    : escrow_(escrow), limiter_(limiter), options_(std::move(options)) {}

Result<VerifyOutcome> VerifyService::Verify(const CallContext& call,
                                            const VerifyRequestData& request, std::string bytes) {
  if (request.asset_id.empty()) return InvalidArgument("asset_id is required");
  if (!(request.p_threshold > 0 && request.p_threshold < 1)) {
    return InvalidArgument("p_threshold must be in (0, 1), got " +
                           std::to_string(request.p_threshold));
  }
  PM_ASSIGN_OR_RETURN(CloudFormat suspect_format,
                      ResolveCloudFormat(request.format, request.name, bytes));

  storage::Asset asset;
  storage::KeyMaterial key;
  std::vector<storage::PatchCacheEntry> cache;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(asset, tx.assets().Get(request.asset_id));
    PM_ASSIGN_OR_RETURN(key, tx.keys().GetKeyMaterial(asset.key_name, asset.key_version));
    PM_ASSIGN_OR_RETURN(cache, tx.assets().ListPatchCache(asset.id));
    return Status::Ok();
  }));

  VerifyOutcome out;
  out.asset_id = asset.id;
  out.p_threshold = request.p_threshold;
  out.suspect_sha256 = storage::Sha256Hex(bytes);

  storage::BlobStore& blobs = escrow_->blobs();
  // The escrow's own blobs: any failure is data loss on our side, never the
  // caller's NOT_FOUND or INVALID_ARGUMENT.
  auto escrowed = [&](const std::string& hash, std::string_view what) -> Result<std::string> {
    Result<std::string> bytes = blobs.Get(hash);
    if (!bytes.ok()) {
      return DataLoss("escrowed " + std::string(what) + " of asset " + asset.id +
                      " is unreadable: " + bytes.status().ToString());
    }
    return bytes;
  };
  PM_ASSIGN_OR_RETURN(std::string original_bytes, escrowed(asset.original_blob, "original"));
  PM_ASSIGN_OR_RETURN(std::string record_bytes, escrowed(asset.record_blob, "record"));
  Result<EmbedRecord> parsed_record = ParseRecord(record_bytes);
  if (!parsed_record.ok()) {
    return DataLoss("escrowed record of asset " + asset.id +
                    " does not parse: " + parsed_record.status().ToString());
  }
  EmbedRecord record = std::move(parsed_record).value();
  const size_t patch_count = record.patches.size();
  // The eigenvalues the record holds, kept to check any recomputed basis.
  std::vector<Eigen::VectorXd> recorded_eigenvalues(patch_count);
  for (size_t i = 0; i < patch_count && i < record.bases.size(); ++i) {
    recorded_eigenvalues[i] = record.bases[i].eigenvalues;
  }

  // Each patch's basis is loaded when core asks for it (from worker threads),
  // so at most one basis per worker is in memory.
  std::vector<std::string> cache_blob(patch_count);
  for (const storage::PatchCacheEntry& entry : cache) {
    if (entry.patch_index >= 0 && static_cast<size_t>(entry.patch_index) < patch_count) {
      cache_blob[static_cast<size_t>(entry.patch_index)] = entry.blob_hash;
    }
  }
  record.bases.clear();  // empty: Verify then asks basis_source

  std::mutex mu;                                         // guards `repaired` and `notes`
  std::vector<std::pair<size_t, std::string>> repaired;  // patch, new blob hash
  std::vector<std::pair<size_t, std::string>> notes;
  {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                        limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
    call.Report("parse", 0);
    // The original was accepted at Embed; a limit lowered since must not stop
    // its verification, so it is read with the default options.
    PM_ASSIGN_OR_RETURN(CloudFormat original_format,
                        ResolveCloudFormat(asset.input_format, "", original_bytes));
    Result<CloudFile> parsed_original = CloudFile::Parse(original_bytes, original_format);
    if (!parsed_original.ok()) {
      return DataLoss("escrowed original of asset " + asset.id +
                      " does not parse: " + parsed_original.status().ToString());
    }
    CloudFile original = std::move(parsed_original).value();
    original_bytes.clear();
    original_bytes.shrink_to_fit();
    CloudReadOptions read_options{.max_points = options_.max_points};
    PM_ASSIGN_OR_RETURN(CloudFile suspect, CloudFile::Parse(bytes, suspect_format, read_options));
    bytes.clear();
    bytes.shrink_to_fit();
    call.Report("parse", 1, suspect.Describe());

    // A cached basis, or "missing" / "corrupt" / "inconsistent ..." why not.
    auto load_cached = [&](size_t i, std::string* problem) -> std::optional<PatchBasis> {
      if (cache_blob[i].empty()) {
        *problem = "missing";
        return std::nullopt;
      }
      Result<std::string> blob = blobs.Get(cache_blob[i]);
      if (!blob.ok()) {
        *problem = blob.status().code() == StatusCode::kNotFound ? "missing" : "corrupt";
        return std::nullopt;
      }
      Result<PatchBasis> basis = ParseBasis(*blob);
      if (!basis.ok()) {
        *problem = "corrupt";
        return std::nullopt;
      }
      // A well-formed blob of another patch or asset is as useless as a corrupt one.
      if (basis->vectors.rows() != static_cast<Eigen::Index>(record.patches[i].size()) ||
          (recorded_eigenvalues[i].size() > 0 &&
           !CheckEigenvalues(basis->eigenvalues, recorded_eigenvalues[i], i).ok())) {
        *problem = "inconsistent with the record";
        return std::nullopt;
      }
      return std::move(basis).value();
    };

    VerifyOptions options;
    options.registration = request.registration;
    options.correspondences = request.correspondences;
    options.p_threshold = request.p_threshold;
    options.threads = options_.core_threads;
    options.basis_source = [&](size_t i) -> Result<PatchBasis> {
      if (i >= patch_count) return Internal("basis of patch " + std::to_string(i) + " requested");
      std::string problem;
      if (std::optional<PatchBasis> cached = load_cached(i, &problem)) return std::move(*cached);
      spdlog::warn("recomputing eigenvectors for asset {} patch {} (cache {})", asset.id, i,
                   problem);
      if (recorded_eigenvalues[i].size() == 0) {
        return DataLoss("patch " + std::to_string(i) +
                        ": the record holds no eigenvalues to check a recomputed basis against");
      }
      PM_ASSIGN_OR_RETURN(PatchBasis basis, ComputePatchBasis(original.cloud(), record, i));
      PM_RETURN_IF_ERROR(CheckEigenvalues(basis.eigenvalues, recorded_eigenvalues[i], i));
      PM_ASSIGN_OR_RETURN(std::string hash, blobs.Put(SerializeBasis(basis)));
      std::lock_guard lock(mu);
      repaired.emplace_back(i, std::move(hash));
      notes.emplace_back(i, "patch " + std::to_string(i) + ": eigenvector cache " + problem +
                                ", recomputed and checked");
      return basis;
    };
    Progress progress{
        .report = [&](std::string_view stage, double f) { call.Report(stage, f); },
        .cancelled = [&] { return call.Cancelled(); },
    };
    PM_ASSIGN_OR_RETURN(out.report, pointmark::Verify(original.cloud(), record, key.secret,
                                                      suspect.cloud(), options, progress));
  }
  std::sort(notes.begin(), notes.end());
  for (auto& [patch, note] : notes) out.notes.push_back(std::move(note));
  out.eigen_cache_used = repaired.empty();
  if (call.Cancelled()) return Cancelled("cancelled before recording the claim");

  call.Report("store", 0);
  out.report_json = ReportToJson(out, request.name);
  storage::NewClaim claim;
  claim.asset_id = asset.id;
  claim.caller = call.caller.token_id;
  claim.suspect_sha256 = out.suspect_sha256;
  claim.decision = out.report.present ? storage::Decision::kPresent : storage::Decision::kAbsent;
  claim.p_value =
      std::isfinite(out.report.p_value) ? std::clamp(out.report.p_value, 0.0, 1.0) : 1.0;
  claim.c_hat = std::isfinite(out.report.c_hat) ? out.report.c_hat : 0.0;
  claim.report_json = out.report_json;
  claim.registration_method = out.report.registration;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(storage::Claim recorded, tx.claims().Record(claim));
    out.claim_id = recorded.id;
    out.time_us = recorded.created_at_us;
    for (const auto& [patch, hash] : repaired) {
      PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(asset.id, static_cast<int64_t>(patch), hash));
    }
    return tx.audit()
        .Append({call.caller.token_id, "Verify", recorded.id,
                 std::string("OK ") + std::string(storage::DecisionName(claim.decision)) +
                     " asset " + asset.id})
        .status();
  }));
  call.Report("store", 1);
  return out;
}

}  // namespace pointmark::server
