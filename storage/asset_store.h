// Watermarked assets and their per-patch eigenvector cache.
//
// An asset row names its blobs by hash (hex SHA-256); the blobs must have been
// committed to the BlobStore before the row is (see blob_store.h). The record
// blob (the method's parameters and patch layout, serialised by core) and the
// JSON fields are opaque here.
//
// Idempotency: external_id is unique when present. Create with an external_id
// already stored returns the stored asset (created = false) when the retry
// asks for the same thing (CheckSameRequest), and fails with kAlreadyExists
// naming the field otherwise.
//
// Use only through Escrow's Tx (inside a transaction). Not thread-safe.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "storage/clock.h"
#include "storage/database.h"
#include "storage/pagination.h"

namespace pointmark::storage {

struct NewAsset {
  std::optional<std::string> external_id;  // client-chosen, 1-256 bytes
  std::string name;                        // free-form, may be empty
  std::string recipient;                   // who received this copy; may be empty
  std::string input_format;                // e.g. "ply", "xyz"
  std::string input_sha256;                // hex SHA-256 of the uploaded bytes
  std::string original_blob;               // hex hashes in the BlobStore
  std::string marked_blob;
  std::string record_blob;
  std::string key_name;  // must name an existing key version
  int64_t key_version = 0;
  std::string params_json = "{}";
  std::string distortion_json = "{}";
  int64_t point_count = 0;  // >= 0
  // The copy's nonce as 32 lowercase hex characters, the same as its record's
  // (core/watermark.h EmbedRecord::copy_nonce); none for assets marked before
  // copies had their own marks (schema v3).
  std::optional<std::string> copy_nonce;
  // Patches of its record; none for assets marked before schema v5 (their
  // cache rows, one per patch, count them).
  std::optional<int64_t> patch_count;
};

struct Asset : NewAsset {
  std::string id;  // "ast_" + 16 hex chars
  int64_t created_at_us = 0;
};

struct CreateAssetResult {
  Asset asset;
  bool created = false;  // false: an idempotent repeat returned the stored asset
};

struct ListAssetsOptions {
  int page_size = 0;                     // see EffectivePageSize
  std::string page_token;                // "" for the first page
  std::optional<std::string> recipient;  // exact match filter
  std::optional<std::string> key_name;   // exact match filter
};

// What core derives from an asset once and the escrow keeps (table
// asset_derived): one blob per kind.
enum class DerivedKind {
  kRegistrationFeatures,  // core/record_io.h SerializeFeatures
  kIdentifySignature,     // core/identify/asset_signature.h
};
// "registration_features", "identify_signature" (the column's values).
std::string_view DerivedKindName(DerivedKind kind);

struct PatchCacheEntry {
  int64_t patch_index = 0;
  std::string blob_hash;
  std::optional<int64_t> bytes;  // the blob's size; unknown for rows before schema v5
};

// Ok when `retry` (same external id) asks for what `stored` was made from:
// the same input sha256, recipient, key name and params_json (a retry after a
// key rotation gets the stored copy); kAlreadyExists naming the first field
// that differs, with both values, otherwise.
Status CheckSameRequest(const Asset& stored, const NewAsset& retry);

class AssetStore {
 public:
  // Constructed by Escrow; pointers must outlive this.
  AssetStore(Database* db, const Clock* clock);

  // kInvalidArgument for malformed hashes or fields; kFailedPrecondition if the
  // key version does not exist; kAlreadyExists as described above.
  Result<CreateAssetResult> Create(const NewAsset& asset);
  Result<Asset> Get(std::string_view id);  // kNotFound
  Result<std::optional<Asset>> FindByExternalId(std::string_view external_id);
  // Oldest first.
  Result<Page<Asset>> List(const ListAssetsOptions& options);
  // Every asset whose original is `original_blob` (the copies of one source,
  // one per Embed), oldest first.
  Result<std::vector<Asset>> ListCopies(std::string_view original_blob);

  // Inserts or replaces the cache entry of (asset, patch), with its blob's
  // size when known; kFailedPrecondition (foreign key) if the asset does not
  // exist.
  Status PutPatchCache(std::string_view asset_id, int64_t patch_index, std::string_view blob_hash,
                       std::optional<int64_t> bytes = std::nullopt);
  // Ordered by patch index.
  Result<std::vector<PatchCacheEntry>> ListPatchCache(std::string_view asset_id);

  // The eigenvector cache's size budget (ServiceOptions::basis_cache_budget_bytes):
  // Marks the asset's cache as used now (Embed, Verify): one more use.
  Status TouchCache(std::string_view asset_id);
  // The bytes of every cache row (rows of unknown size count 0).
  Result<int64_t> CacheBytes();
  // Drops the cache rows of the least recently used assets, whole assets at a
  // time (an asset never touched counts from its creation), until the rows
  // left hold at most `budget_bytes`; returns the assets dropped, oldest
  // first. Their blobs become unreferenced, and GC removes them after its
  // grace period; Verify recomputes a dropped basis (server/basis_cache.h).
  Result<std::vector<std::string>> EvictCaches(int64_t budget_bytes);

  // Inserts or replaces the (asset, kind) row; errors as PutPatchCache.
  Status PutDerived(std::string_view asset_id, DerivedKind kind, std::string_view blob_hash);
  // The blob hash of (asset, kind), or nullopt when there is none yet (assets
  // embedded before schema v2, until a call derives it).
  Result<std::optional<std::string>> GetDerived(std::string_view asset_id, DerivedKind kind);

  // Every blob hash any asset, cache or derived row names (the GC's live set).
  Result<std::vector<std::string>> ReferencedBlobs();

 private:
  Database* db_;
  const Clock* clock_;
};

}  // namespace pointmark::storage
