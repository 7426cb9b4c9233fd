// BasisCache: the eigenvector cache of one asset, as one Verify reads it.
//
// Each patch's basis (the eigenvectors its watermark lives in) is escrowed at
// Embed as a cache blob (SerializeBasis), one cache row per patch. A blob that
// is lost or damaged must not lose a verification: the basis is recomputed
// from the escrowed original and accepted only if its eigenvalues match the
// ones the record kept at embedding. The recomputed blob is returned as a
// repair for the caller to write back with the claim.
//
// Ownership: `blobs`, `original` and `record` are not owned and must outlive
// the cache. Thread safety: all methods may be called from many threads at
// once (core's Verify calls Get from its workers).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/watermark.h"
#include "storage/escrow.h"

namespace pointmark::server {

// A cache row to write back: patch `patch` now has blob `blob_hash` of
// `bytes` bytes.
struct BasisRepair {
  size_t patch = 0;
  std::string blob_hash;
  int64_t bytes = 0;
};

// After an Embed or Verify used `asset_id`'s cache, in its transaction: marks
// the cache used now, and with a budget > 0 (ServiceOptions::
// basis_cache_budget_bytes) drops the least recently used assets' caches
// until the budget holds (storage::AssetStore::EvictCaches). -1: no limit.
Status FitBasisCacheBudget(storage::Tx& tx, const std::string& asset_id, int64_t budget_bytes);

class BasisCache {
 public:
  // `record` is the escrowed record (SerializeRecordForEscrow): its bases,
  // when present, hold the eigenvalues found at embedding (no vectors); they
  // are copied here. After construction only the record's patches and
  // parameters are read, so the caller may clear its bases. `entries` are the
  // asset's cache rows; a row naming a patch outside the record is ignored.
  // `asset_id` only names the asset in log lines.
  // `store_recomputed` false (the cache is off): a recomputed basis is
  // checked and used, but not written, and no repair is recorded.
  BasisCache(storage::BlobStore* blobs, std::string asset_id, const PointCloud* original,
             const EmbedRecord* record, const std::vector<storage::PatchCacheEntry>& entries,
             bool store_recomputed = true);

  // The basis of `patch`: its cache blob's when the blob is readable, parses,
  // has one row per point of the patch and (when the record holds eigenvalues
  // for the patch) eigenvalues within a relative 1e-6 of the record's.
  // Otherwise the basis is recomputed (ComputePatchBasis), checked against the
  // record's eigenvalues, written as a new blob, logged as a warning and noted.
  // The original is checked against the record (CheckRecord) once, at the
  // first recompute.
  // kDataLoss when a recomputed basis does not match the record, or the record
  // holds no eigenvalues to check it against; kInternal for a patch outside
  // the record; ComputePatchBasis's and the blob write's errors as they are.
  Result<PatchBasis> Get(size_t patch);

  // One note per recomputed patch, ordered by patch:
  // "patch 4: eigenvector cache missing, recomputed and checked".
  std::vector<std::string> Notes() const;
  // The new blob of each recomputed patch, ordered by patch.
  std::vector<BasisRepair> Repairs() const;

 private:
  // The cached basis of `patch`, or why not ("missing", "corrupt",
  // "inconsistent with the record") in `problem`.
  std::optional<PatchBasis> LoadCached(size_t patch, std::string* problem) const;
  // Recomputes, checks and stores the basis of `patch`; records the repair.
  Result<PatchBasis> Recompute(size_t patch, const std::string& problem);
  // The original checked against the record, by the first recompute only:
  // the check hashes the whole cloud, and a lost cache may need every patch.
  Result<const CheckedRecord*> Checked();

  storage::BlobStore* blobs_;
  const std::string asset_id_;
  const PointCloud* original_;
  const EmbedRecord* record_;
  std::vector<Eigen::VectorXd> recorded_eigenvalues_;  // per patch; empty = none recorded
  std::vector<std::string> blob_hashes_;               // per patch; empty = no cache row

  std::once_flag check_once_;
  std::optional<CheckedRecord> checked_;  // set by Checked() when the check passed
  Status check_status_;                   // its error otherwise

  const bool store_recomputed_;
  mutable std::mutex mu_;  // guards repairs_ and notes_
  std::vector<BasisRepair> repairs_;
  std::vector<std::pair<size_t, std::string>> notes_;  // patch, note
};

}  // namespace pointmark::server
