#include "storage/asset_store.h"

#include "storage/crypto.h"

namespace pointmark::storage {
namespace {

constexpr char kPageKind[] = "asset";
constexpr char kColumns[] =
    "seq, id, external_id, name, recipient, input_format, input_sha256, original_blob, "
    "marked_blob, record_blob, key_name, key_version, params_json, distortion_json, point_count, "
    "created_at_us, copy_nonce, patch_count";

Asset ReadRow(const Statement& st) {
  Asset a;
  a.id = st.ColumnText(1);
  a.external_id = st.ColumnOptionalText(2);
  a.name = st.ColumnText(3);
  a.recipient = st.ColumnText(4);
  a.input_format = st.ColumnText(5);
  a.input_sha256 = st.ColumnText(6);
  a.original_blob = st.ColumnText(7);
  a.marked_blob = st.ColumnText(8);
  a.record_blob = st.ColumnText(9);
  a.key_name = st.ColumnText(10);
  a.key_version = st.ColumnInt64(11);
  a.params_json = st.ColumnText(12);
  a.distortion_json = st.ColumnText(13);
  a.point_count = st.ColumnInt64(14);
  a.created_at_us = st.ColumnInt64(15);
  a.copy_nonce = st.ColumnOptionalText(16);
  a.patch_count = st.ColumnOptionalInt64(17);
  return a;
}

Status Validate(const NewAsset& a) {
  if (a.external_id.has_value() && (a.external_id->empty() || a.external_id->size() > 256)) {
    return InvalidArgument("external_id has " + std::to_string(a.external_id->size()) +
                           " bytes, must have 1-256");
  }
  const std::pair<const char*, const std::string*> hashes[] = {{"input_sha256", &a.input_sha256},
                                                               {"original_blob", &a.original_blob},
                                                               {"marked_blob", &a.marked_blob},
                                                               {"record_blob", &a.record_blob}};
  for (const auto& [field, value] : hashes) {
    if (!IsSha256Hex(*value)) {
      return InvalidArgument(std::string(field) + " must be 64 lowercase hex characters");
    }
  }
  if (a.patch_count.has_value() && *a.patch_count < 0) {
    return InvalidArgument("patch_count is " + std::to_string(*a.patch_count) + ", must be >= 0");
  }
  if (a.copy_nonce.has_value() &&
      (a.copy_nonce->size() != 32 ||
       a.copy_nonce->find_first_not_of("0123456789abcdef") != std::string::npos)) {
    return InvalidArgument("copy_nonce must be 32 lowercase hex characters");
  }
  if (a.point_count < 0) {
    return InvalidArgument("point_count is " + std::to_string(a.point_count) + ", must be >= 0");
  }
  if (a.key_version < 1) {
    return InvalidArgument("key_version is " + std::to_string(a.key_version) + ", must be >= 1");
  }
  return Status::Ok();
}

}  // namespace

AssetStore::AssetStore(Database* db, const Clock* clock) : db_(db), clock_(clock) {}

Result<CreateAssetResult> AssetStore::Create(const NewAsset& asset) {
  PM_RETURN_IF_ERROR(Validate(asset));
  if (asset.external_id.has_value()) {
    PM_ASSIGN_OR_RETURN(std::optional<Asset> existing, FindByExternalId(*asset.external_id));
    if (existing.has_value()) {
      PM_RETURN_IF_ERROR(CheckSameRequest(*existing, asset));
      return CreateAssetResult{std::move(*existing), false};
    }
  }
  PM_ASSIGN_OR_RETURN(Statement key,
                      db_->Prepare("SELECT 1 FROM key_versions WHERE name = ?1 AND version = ?2"));
  key.Bind(1, asset.key_name).Bind(2, asset.key_version);
  PM_ASSIGN_OR_RETURN(bool key_exists, key.Step());
  if (!key_exists) {
    return FailedPrecondition("key '" + asset.key_name + "' version " +
                              std::to_string(asset.key_version) + " does not exist");
  }

  CreateAssetResult out;
  static_cast<NewAsset&>(out.asset) = asset;
  PM_ASSIGN_OR_RETURN(std::string id_bytes, RandomBytes(8));
  out.asset.id = "ast_" + HexEncode(id_bytes);
  out.asset.created_at_us = (*clock_)();
  out.created = true;
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(
          "INSERT INTO assets (id, external_id, name, recipient, input_format, input_sha256, "
          "original_blob, marked_blob, record_blob, key_name, key_version, params_json, "
          "distortion_json, point_count, created_at_us, copy_nonce, patch_count) "
          "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17)"));
  const Asset& a = out.asset;
  st.Bind(1, a.id)
      .Bind(2, a.external_id)
      .Bind(3, a.name)
      .Bind(4, a.recipient)
      .Bind(5, a.input_format)
      .Bind(6, a.input_sha256)
      .Bind(7, a.original_blob)
      .Bind(8, a.marked_blob)
      .Bind(9, a.record_blob)
      .Bind(10, a.key_name)
      .Bind(11, a.key_version)
      .Bind(12, a.params_json)
      .Bind(13, a.distortion_json)
      .Bind(14, a.point_count)
      .Bind(15, a.created_at_us)
      .Bind(16, a.copy_nonce);
  if (a.patch_count.has_value()) st.Bind(17, *a.patch_count);
  PM_RETURN_IF_ERROR(st.Run());
  return out;
}

Result<Asset> AssetStore::Get(std::string_view id) {
  PM_ASSIGN_OR_RETURN(
      Statement st, db_->Prepare(std::string("SELECT ") + kColumns + " FROM assets WHERE id = ?1"));
  st.Bind(1, id);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return NotFound("asset '" + std::string(id.substr(0, 40)) + "' does not exist");
  return ReadRow(st);
}

Status CheckSameRequest(const Asset& stored, const NewAsset& retry) {
  const auto differs = [&](std::string_view field, const std::string& was, const std::string& now) {
    return AlreadyExists("external_id '" + stored.external_id.value_or("") +
                         "' already names asset " + stored.id + " made with " + std::string(field) +
                         " " + Quote(was) + "; this request has " + Quote(now));
  };
  if (stored.input_sha256 != retry.input_sha256) {
    return differs("input sha256", stored.input_sha256, retry.input_sha256);
  }
  if (stored.recipient != retry.recipient)
    return differs("recipient", stored.recipient, retry.recipient);
  if (stored.key_name != retry.key_name) return differs("key", stored.key_name, retry.key_name);
  if (stored.params_json != retry.params_json) {
    return differs("params", stored.params_json, retry.params_json);
  }
  return Status::Ok();
}

Result<std::optional<Asset>> AssetStore::FindByExternalId(std::string_view external_id) {
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(std::string("SELECT ") + kColumns +
                                                 " FROM assets WHERE external_id = ?1"));
  st.Bind(1, external_id);
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<Asset>();
  return std::optional<Asset>(ReadRow(st));
}

Result<std::vector<Asset>> AssetStore::ListCopies(std::string_view original_blob) {
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare(std::string("SELECT ") + kColumns +
                                   " FROM assets WHERE original_blob = ?1 ORDER BY seq"));
  st.Bind(1, original_blob);
  std::vector<Asset> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    out.push_back(ReadRow(st));
  }
  return out;
}

Result<Page<Asset>> AssetStore::List(const ListAssetsOptions& options) {
  PM_ASSIGN_OR_RETURN(int page_size, EffectivePageSize(options.page_size));
  PM_ASSIGN_OR_RETURN(int64_t after, DecodePageToken(kPageKind, options.page_token));
  // Filters are appended only when set, so SQLite can use the matching index.
  std::string sql = std::string("SELECT ") + kColumns + " FROM assets WHERE seq > ?1";
  if (options.recipient.has_value()) sql += " AND recipient = ?2";
  if (options.key_name.has_value()) sql += " AND key_name = ?3";
  sql += " ORDER BY seq LIMIT ?4";
  PM_ASSIGN_OR_RETURN(Statement st, db_->Prepare(sql));
  // One row more than the page tells whether another page exists.
  st.Bind(1, after).Bind(4, page_size + 1);
  if (options.recipient.has_value()) st.Bind(2, *options.recipient);
  if (options.key_name.has_value()) st.Bind(3, *options.key_name);
  return CollectPage<Asset>(st, page_size, kPageKind, ReadRow);
}

Status AssetStore::PutPatchCache(std::string_view asset_id, int64_t patch_index,
                                 std::string_view blob_hash, std::optional<int64_t> bytes) {
  if (patch_index < 0) {
    return InvalidArgument("patch_index is " + std::to_string(patch_index) + ", must be >= 0");
  }
  if (!IsSha256Hex(blob_hash))
    return InvalidArgument("blob_hash must be 64 lowercase hex characters");
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("INSERT INTO asset_patch_cache (asset_id, patch_index, blob_hash, bytes) "
                   "VALUES (?1, ?2, ?3, ?4) ON CONFLICT (asset_id, patch_index) "
                   "DO UPDATE SET blob_hash = excluded.blob_hash, bytes = excluded.bytes"));
  if (bytes.has_value() && *bytes < 0) return InvalidArgument("cache blob bytes is negative");
  st.Bind(1, asset_id).Bind(2, patch_index).Bind(3, blob_hash);
  if (bytes.has_value()) st.Bind(4, *bytes);
  Status s = st.Run();
  if (s.code() == StatusCode::kFailedPrecondition) {
    return FailedPrecondition("asset '" + std::string(asset_id.substr(0, 40)) + "' does not exist");
  }
  return s;
}

Result<std::vector<PatchCacheEntry>> AssetStore::ListPatchCache(std::string_view asset_id) {
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("SELECT patch_index, blob_hash, bytes FROM asset_patch_cache "
                                   "WHERE asset_id = ?1 ORDER BY patch_index"));
  st.Bind(1, asset_id);
  std::vector<PatchCacheEntry> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out.push_back({st.ColumnInt64(0), st.ColumnText(1), st.ColumnOptionalInt64(2)});
  }
}

Status AssetStore::TouchCache(std::string_view asset_id) {
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("INSERT INTO asset_cache_use (asset_id, last_used_us, uses) VALUES (?1, ?2, 1) "
                   "ON CONFLICT (asset_id) DO UPDATE SET last_used_us = excluded.last_used_us, "
                   "uses = asset_cache_use.uses + 1"));
  st.Bind(1, asset_id).Bind(2, (*clock_)());
  Status s = st.Run();
  if (s.code() == StatusCode::kFailedPrecondition) {
    return FailedPrecondition("asset '" + std::string(asset_id.substr(0, 40)) + "' does not exist");
  }
  return s;
}

Result<int64_t> AssetStore::CacheBytes() {
  return db_->QueryInt64("SELECT COALESCE(SUM(bytes), 0) FROM asset_patch_cache");
}

Result<std::vector<std::string>> AssetStore::EvictCaches(int64_t budget_bytes) {
  if (budget_bytes < 0) return InvalidArgument("cache budget is negative");
  PM_ASSIGN_OR_RETURN(int64_t total, CacheBytes());
  std::vector<std::string> evicted;
  if (total <= budget_bytes) return evicted;
  // Oldest use first; the assets' own bytes beside them.
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("SELECT c.asset_id, COALESCE(SUM(c.bytes), 0) AS size, "
                                   "COALESCE(MAX(u.last_used_us), MAX(a.created_at_us)) AS used "
                                   "FROM asset_patch_cache c JOIN assets a ON a.id = c.asset_id "
                                   "LEFT JOIN asset_cache_use u ON u.asset_id = c.asset_id "
                                   "GROUP BY c.asset_id ORDER BY used, c.asset_id"));
  std::vector<std::pair<std::string, int64_t>> order;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) break;
    order.emplace_back(st.ColumnText(0), st.ColumnInt64(1));
  }
  PM_ASSIGN_OR_RETURN(Statement drop,
                      db_->Prepare("DELETE FROM asset_patch_cache WHERE asset_id = ?1"));
  for (const auto& [asset_id, size] : order) {
    if (total <= budget_bytes) break;
    drop.Reset();
    drop.Bind(1, asset_id);
    PM_RETURN_IF_ERROR(drop.Run());
    total -= size;
    evicted.push_back(asset_id);
  }
  return evicted;
}

std::string_view DerivedKindName(DerivedKind kind) {
  switch (kind) {
    case DerivedKind::kRegistrationFeatures:
      return "registration_features";
    case DerivedKind::kIdentifySignature:
      return "identify_signature";
  }
  return "unknown";
}

Status AssetStore::PutDerived(std::string_view asset_id, DerivedKind kind,
                              std::string_view blob_hash) {
  if (!IsSha256Hex(blob_hash))
    return InvalidArgument("blob_hash must be 64 lowercase hex characters");
  PM_ASSIGN_OR_RETURN(Statement st,
                      db_->Prepare("INSERT INTO asset_derived (asset_id, kind, blob_hash) "
                                   "VALUES (?1, ?2, ?3) ON CONFLICT (asset_id, kind) "
                                   "DO UPDATE SET blob_hash = excluded.blob_hash"));
  st.Bind(1, asset_id).Bind(2, DerivedKindName(kind)).Bind(3, blob_hash);
  Status s = st.Run();
  if (s.code() == StatusCode::kFailedPrecondition) {
    return FailedPrecondition("asset '" + std::string(asset_id.substr(0, 40)) + "' does not exist");
  }
  return s;
}

Result<std::optional<std::string>> AssetStore::GetDerived(std::string_view asset_id,
                                                          DerivedKind kind) {
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare("SELECT blob_hash FROM asset_derived WHERE asset_id = ?1 AND kind = ?2"));
  st.Bind(1, asset_id).Bind(2, DerivedKindName(kind));
  PM_ASSIGN_OR_RETURN(bool row, st.Step());
  if (!row) return std::optional<std::string>();
  return std::optional<std::string>(st.ColumnText(0));
}

Result<std::vector<std::string>> AssetStore::ReferencedBlobs() {
  PM_ASSIGN_OR_RETURN(
      Statement st,
      db_->Prepare(
          "SELECT original_blob FROM assets UNION SELECT marked_blob FROM assets "
          "UNION SELECT record_blob FROM assets UNION SELECT blob_hash FROM asset_patch_cache "
          "UNION SELECT blob_hash FROM asset_derived"));
  std::vector<std::string> out;
  while (true) {
    PM_ASSIGN_OR_RETURN(bool row, st.Step());
    if (!row) return out;
    out.push_back(st.ColumnText(0));
  }
}

}  // namespace pointmark::storage
