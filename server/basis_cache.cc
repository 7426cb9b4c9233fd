#include "server/basis_cache.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/record_io.h"

namespace pointmark::server {
namespace {

// Relative tolerance between recomputed (or cached) and recorded eigenvalues.
constexpr double kEigenvalueTolerance = 1e-6;

// kDataLoss unless `computed` has as many eigenvalues as `recorded` and each
// is within kEigenvalueTolerance (relative) of the recorded one.
Status CheckEigenvalues(const Eigen::VectorXd& computed, const Eigen::VectorXd& recorded,
                        size_t patch) {
  if (computed.size() != recorded.size()) {
    return DataLoss("patch " + std::to_string(patch) + ": recomputed basis has " +
                    std::to_string(computed.size()) + " eigenvalues, the record " +
                    std::to_string(recorded.size()));
  }
  for (Eigen::Index j = 0; j < recorded.size(); ++j) {
    double a = computed[j], b = recorded[j];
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

Status FitBasisCacheBudget(storage::Tx& tx, const std::string& asset_id, int64_t budget_bytes) {
  PM_RETURN_IF_ERROR(tx.assets().TouchCache(asset_id));
  if (budget_bytes <= 0) return Status::Ok();
  PM_ASSIGN_OR_RETURN(std::vector<std::string> dropped, tx.assets().EvictCaches(budget_bytes));
  if (!dropped.empty()) {
    spdlog::info("eigenvector cache budget {} bytes: dropped the caches of {} assets (oldest {})",
                 budget_bytes, dropped.size(), dropped.front());
  }
  return Status::Ok();
}

BasisCache::BasisCache(storage::BlobStore* blobs, std::string asset_id, const PointCloud* original,
                       const EmbedRecord* record,
                       const std::vector<storage::PatchCacheEntry>& entries, bool store_recomputed)
    : blobs_(blobs),
      asset_id_(std::move(asset_id)),
      original_(original),
      record_(record),
      store_recomputed_(store_recomputed) {
  const size_t patch_count = record->patches.size();
  recorded_eigenvalues_.resize(patch_count);
  for (size_t i = 0; i < patch_count && i < record->bases.size(); ++i) {
    recorded_eigenvalues_[i] = record->bases[i].eigenvalues;
  }
  blob_hashes_.resize(patch_count);
  for (const storage::PatchCacheEntry& entry : entries) {
    if (entry.patch_index >= 0 && static_cast<size_t>(entry.patch_index) < patch_count) {
      blob_hashes_[static_cast<size_t>(entry.patch_index)] = entry.blob_hash;
    }
  }
}

Result<PatchBasis> BasisCache::Get(size_t patch) {
  if (patch >= blob_hashes_.size()) {
    return Internal("basis of patch " + std::to_string(patch) + " requested");
  }
  std::string problem;
  if (std::optional<PatchBasis> cached = LoadCached(patch, &problem)) return std::move(*cached);
  return Recompute(patch, problem);
}

std::optional<PatchBasis> BasisCache::LoadCached(size_t patch, std::string* problem) const {
  if (blob_hashes_[patch].empty()) {
    *problem = store_recomputed_ ? "not cached" : "off";
    return std::nullopt;
  }
  Result<std::string> blob = blobs_->Get(blob_hashes_[patch]);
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
  const Eigen::VectorXd& recorded = recorded_eigenvalues_[patch];
  if (basis->vectors.rows() != static_cast<Eigen::Index>(record_->patches[patch].size()) ||
      (recorded.size() > 0 && !CheckEigenvalues(basis->eigenvalues, recorded, patch).ok())) {
    *problem = "inconsistent with the record";
    return std::nullopt;
  }
  return std::move(basis).value();
}

Result<PatchBasis> BasisCache::Recompute(size_t patch, const std::string& problem) {
  // No row is what a cache budget (or no cache) leaves; a row whose blob is
  // gone or wrong is damage.
  if (blob_hashes_[patch].empty()) {
    spdlog::info("recomputing eigenvectors for asset {} patch {} (cache {})", asset_id_, patch,
                 problem);
  } else {
    spdlog::warn("recomputing eigenvectors for asset {} patch {} (cache {})", asset_id_, patch,
                 problem);
  }
  const Eigen::VectorXd& recorded = recorded_eigenvalues_[patch];
  if (recorded.size() == 0) {
    return DataLoss("patch " + std::to_string(patch) +
                    ": the record holds no eigenvalues to check a recomputed basis against");
  }
  PM_ASSIGN_OR_RETURN(const CheckedRecord* checked, Checked());
  PM_ASSIGN_OR_RETURN(PatchBasis basis, ComputePatchBasis(*checked, patch));
  PM_RETURN_IF_ERROR(CheckEigenvalues(basis.eigenvalues, recorded, patch));
  std::string serialized = store_recomputed_ ? SerializeBasis(basis) : std::string();
  std::string hash;
  if (store_recomputed_) {
    PM_ASSIGN_OR_RETURN(hash, blobs_->Put(serialized));
  }
  std::lock_guard lock(mu_);
  if (store_recomputed_) {
    repairs_.push_back({patch, std::move(hash), static_cast<int64_t>(serialized.size())});
  }
  notes_.emplace_back(patch, "patch " + std::to_string(patch) + ": eigenvector cache " + problem +
                                 ", recomputed and checked");
  return basis;
}

Result<const CheckedRecord*> BasisCache::Checked() {
  std::call_once(check_once_, [this] {
    Result<CheckedRecord> checked = CheckedRecord::Create(original_, record_);
    if (checked.ok()) {
      checked_ = *checked;
    } else {
      check_status_ = checked.status();
    }
  });
  if (!checked_.has_value()) return check_status_;
  return &*checked_;
}

std::vector<std::string> BasisCache::Notes() const {
  std::vector<std::pair<size_t, std::string>> sorted;
  {
    std::lock_guard lock(mu_);
    sorted = notes_;
  }
  std::sort(sorted.begin(), sorted.end());
  std::vector<std::string> notes;
  for (auto& [patch, note] : sorted) notes.push_back(std::move(note));
  return notes;
}

std::vector<BasisRepair> BasisCache::Repairs() const {
  std::vector<BasisRepair> repairs;
  {
    std::lock_guard lock(mu_);
    repairs = repairs_;
  }
  std::sort(repairs.begin(), repairs.end(),
            [](const BasisRepair& a, const BasisRepair& b) { return a.patch < b.patch; });
  return repairs;
}

}  // namespace pointmark::server
