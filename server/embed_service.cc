#include "server/embed_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <mutex>

#include "core/record_io.h"
#include "core/report_json.h"
#include "core/watermark_bits.h"
#include "server/asset_features.h"
#include "server/authenticator.h"
#include "server/basis_cache.h"
#include "storage/crypto.h"

namespace pointmark::server {

// What the heavy step produced: everything the asset row and its blobs need.
struct EmbedService::Marked {
  std::string original_blob;  // the upload, escrowed
  // Per patch: its eigenvector-cache blob and the blob's size; an empty hash
  // when the cache is off (ServiceOptions::basis_cache_budget_bytes = 0).
  std::vector<std::string> basis_blobs;
  std::vector<std::optional<int64_t>> basis_bytes;
  std::vector<PatchBasis> eigenvalues_only;   // per patch: its basis without the vectors
  std::vector<char> solved;                   // per patch: core handed its basis over
  EmbedResult embedded;                       // record.bases empty until AttachEigenvalues
  std::string marked_bytes;                   // in the input's format
  std::string features_blob;                  // the original's registration features
  std::optional<std::string> signature_blob;  // its identify signature (none: not identifiable)
  std::string source_asset_id;                // the copy whose bases were reused; empty when solved
  int64_t points = 0;

  // kInternal unless core handed over one basis per patch; then the record
  // takes their eigenvalues (its escrowed form, SerializeRecordForEscrow).
  Status AttachEigenvalues() {
    const size_t patch_count = embedded.record.patches.size();
    if (solved.size() != patch_count ||
        std::count(solved.begin(), solved.end(), 1) != static_cast<std::ptrdiff_t>(patch_count)) {
      return Internal("core returned " + std::to_string(patch_count) + " patches but " +
                      std::to_string(std::count(solved.begin(), solved.end(), 1)) + " bases");
    }
    embedded.record.bases = std::move(eigenvalues_only);
    return Status::Ok();
  }
};

// An earlier copy of the same original with the same patching parameters:
// a new copy reuses its eigenvectors and derived blobs (issue 12), and only
// its modulation and output are new.
struct EmbedService::SourceCopy {
  std::string asset_id;
  std::vector<std::string> basis_blobs;             // per patch
  std::vector<std::optional<int64_t>> basis_bytes;  // per patch, as its cache rows say
  std::vector<std::vector<int32_t>> patches;        // its layout: ours must be the same
  std::string features_blob;
  std::optional<std::string> signature_blob;
};

Result<std::string> SerializeRecordForEscrow(const EmbedRecord& record) {
  EmbedRecord copy;
  copy.params = record.params;
  copy.frame = record.frame;
  copy.diagonal = record.diagonal;
  copy.point_count = record.point_count;
  copy.original_digest = record.original_digest;
  copy.marked_digest = record.marked_digest;
  copy.patches = record.patches;
  copy.copy_nonce = record.copy_nonce;
  copy.bases.resize(record.bases.size());
  for (size_t i = 0; i < record.bases.size(); ++i) {
    copy.bases[i].eigenvalues = record.bases[i].eigenvalues;
    copy.bases[i].null_dimension = record.bases[i].null_dimension;
    copy.bases[i].vectors.resize(0, record.bases[i].eigenvalues.size());
  }
  return SerializeRecord(copy, /*with_bases=*/true);
}

EmbedService::EmbedService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options)
    : escrow_(escrow), limiter_(limiter), options_(std::move(options)) {}

Result<EmbedOutcome> EmbedService::Embed(const CallContext& call, const EmbedRequestData& request,
                                         std::string bytes) {
  PM_RETURN_IF_ERROR(request.params.Validate());
  if (request.params.prng == PrngMode::kPaper && !options_.allow_paper_prng) {
    return FailedPrecondition(
        "params.prng 'paper' (RAN3 seeded by a 32-bit CRC, searchable without the key) is "
        "disabled on this server; its operator can enable it with --allow-paper-prng");
  }
  PM_ASSIGN_OR_RETURN(CloudFormat format, ResolveCloudFormat(request.format, request.name, bytes));
  const std::string input_sha256 = storage::Sha256Hex(bytes);
  PM_ASSIGN_OR_RETURN(std::optional<storage::Asset> earlier, FindEarlier(request, input_sha256));
  if (earlier.has_value()) return Reuse(call, *earlier);
  PM_ASSIGN_OR_RETURN(storage::KeyMaterial key, PrimaryKey(request));
  PM_ASSIGN_OR_RETURN(std::optional<SourceCopy> source,
                      FindSourceCopy(input_sha256, request.params));
  PM_ASSIGN_OR_RETURN(Marked marked,
                      Mark(call, request.params, format, key, source, std::move(bytes)));
  if (call.Cancelled()) return Cancelled("cancelled before storing");
  PM_RETURN_IF_ERROR(marked.AttachEigenvalues());
  PM_ASSIGN_OR_RETURN(storage::NewAsset row,
                      StoreBlobs(call, request, format, input_sha256, key, &marked));
  return Commit(call, row, std::move(marked));
}

// The asset an earlier Embed stored under request.external_id, if any (none
// without an external id); kAlreadyExists when its input bytes differ.
Result<std::optional<storage::Asset>> EmbedService::FindEarlier(const EmbedRequestData& request,
                                                                const std::string& input_sha256) {
  std::optional<storage::Asset> stored;
  if (request.external_id.empty()) return stored;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(stored, tx.assets().FindByExternalId(request.external_id));
    return Status::Ok();
  }));
  if (!stored.has_value()) return stored;
  const auto refuse = [&](const std::string& field, const std::string& was,
                          const std::string& now) {
    return AlreadyExists("external id '" + request.external_id + "' already names asset " +
                         stored->id + ", made with " + field + " " + was + "; this request has " +
                         now + " (a retry must repeat the request; a new copy needs a new id)");
  };
  if (stored->input_sha256 != input_sha256) {
    return refuse("input sha256", stored->input_sha256, input_sha256);
  }
  if (stored->recipient != request.recipient) {
    return refuse("recipient", Quote(stored->recipient), Quote(request.recipient));
  }
  const std::string key_name =
      request.key_name.empty() ? options_.default_key_name : request.key_name;
  if (stored->key_name != key_name) return refuse("key", Quote(stored->key_name), Quote(key_name));
  const nlohmann::json asked = ParamsToJson(request.params);
  const nlohmann::json was = nlohmann::json::parse(stored->params_json, nullptr, false);
  for (const auto& [field, value] : asked.items()) {
    if (was.is_discarded() || !was.contains(field) || was[field] != value) {
      return refuse("params." + field,
                    was.is_object() && was.contains(field) ? was[field].dump() : "(none)",
                    value.dump());
    }
  }
  return stored;
}

// The newest copy of the original with these bytes whose patching matches
// `params` and whose eigenvector cache and registration features are complete;
// none when there is no such copy (the first Embed of an original).
Result<std::optional<EmbedService::SourceCopy>> EmbedService::FindSourceCopy(
    const std::string& input_sha256, const WatermarkParams& params) {
  std::optional<SourceCopy> found;
  std::string record_blob;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(std::vector<storage::Asset> copies, tx.assets().ListCopies(input_sha256));
    for (auto it = copies.rbegin(); it != copies.rend(); ++it) {
      const nlohmann::json stored = nlohmann::json::parse(it->params_json, nullptr, false);
      Result<WatermarkParams> stored_params = ParamsFromJson(stored);
      if (!stored_params.ok() || !stored_params->SamePatchingAs(params)) continue;
      PM_ASSIGN_OR_RETURN(std::vector<storage::PatchCacheEntry> cache,
                          tx.assets().ListPatchCache(it->id));
      PM_ASSIGN_OR_RETURN(
          std::optional<std::string> features,
          tx.assets().GetDerived(it->id, storage::DerivedKind::kRegistrationFeatures));
      bool complete = features.has_value() && !cache.empty();
      for (size_t k = 0; complete && k < cache.size(); ++k) {
        complete = cache[k].patch_index == static_cast<int64_t>(k);
      }
      if (!complete) continue;
      SourceCopy copy;
      copy.asset_id = it->id;
      for (auto& entry : cache) {
        copy.basis_blobs.push_back(std::move(entry.blob_hash));
        copy.basis_bytes.push_back(entry.bytes);
      }
      copy.features_blob = std::move(*features);
      PM_ASSIGN_OR_RETURN(copy.signature_blob,
                          tx.assets().GetDerived(it->id, storage::DerivedKind::kIdentifySignature));
      record_blob = it->record_blob;
      found = std::move(copy);
      break;
    }
    return Status::Ok();
  }));
  if (!found) return found;
  // The layout to check ours against; a copy whose record cannot be read is
  // no source (this Embed then solves its own bases).
  Result<std::string> bytes = escrow_->blobs().Get(record_blob);
  Result<RecordView> view =
      bytes.ok() ? ParseRecordView(*bytes) : Result<RecordView>(bytes.status());
  if (!view.ok() || view->record.patches.size() != found->basis_blobs.size()) {
    spdlog::warn("copy {} cannot be a source for further copies: {}", found->asset_id,
                 view.ok() ? "its cache does not cover its patches" : view.status().ToString());
    return std::optional<SourceCopy>();
  }
  found->patches = std::move(view->record.patches);
  return found;
}

// The stored asset `stored` with its marked bytes read back (reused = true),
// audited like a fresh Embed: returning a stored asset reveals it.
Result<EmbedOutcome> EmbedService::Reuse(const CallContext& call, const storage::Asset& stored) {
  EmbedOutcome out;
  out.reused = true;
  out.format = stored.input_format;
  PM_ASSIGN_OR_RETURN(out.marked_bytes, escrow_->blobs().Get(stored.marked_blob));
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(RequireNotRevoked(tx, call.caller));
    PM_ASSIGN_OR_RETURN(auto asset, tx.assets().Get(stored.id));
    PM_ASSIGN_OR_RETURN(out.asset, LoadAssetView(tx, std::move(asset)));
    return tx.audit().Append({call.caller.token_id, "Embed", stored.id, "OK reused"}).status();
  }));
  return out;
}

// The primary version of the requested key (ServiceOptions::default_key_name
// when the request names none).
Result<storage::KeyMaterial> EmbedService::PrimaryKey(const EmbedRequestData& request) {
  const std::string key_name =
      request.key_name.empty() ? options_.default_key_name : request.key_name;
  storage::KeyMaterial key;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(key, tx.keys().GetPrimaryKeyMaterial(key_name));
    return Status::Ok();
  }));
  return key;
}

// Under a WorkLimiter slot: parses the upload (at most max_points), escrows
// it, runs core Embed and serializes the marked cloud in the input's format.
// Each patch's basis goes to its cache blob as soon as core has it, so memory
// holds one basis per worker.
Result<EmbedService::Marked> EmbedService::Mark(const CallContext& call,
                                                const WatermarkParams& params, CloudFormat format,
                                                const storage::KeyMaterial& key,
                                                const std::optional<SourceCopy>& source,
                                                std::string bytes) {
  storage::BlobStore& blobs = escrow_->blobs();
  Marked marked;
  PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                      limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
  call.Report("parse", 0);
  CloudReadOptions read_options{.max_points = options_.max_points};
  PM_ASSIGN_OR_RETURN(CloudFile file, CloudFile::Parse(bytes, format, read_options));
  // The parsed file owns a copy of the input: escrow the upload now and drop
  // it, so the eigen stage does not hold two whole copies of the cloud. If a
  // later step fails, the blob is unreferenced and garbage collection takes it.
  PM_ASSIGN_OR_RETURN(marked.original_blob, blobs.Put(bytes));
  bytes.clear();
  bytes.shrink_to_fit();
  marked.points = file.cloud().size();
  call.Report("parse", 1, file.Describe());
  Progress progress{
      .report = [&](std::string_view stage, double f) { call.Report(stage, f); },
      .cancelled = [&] { return call.Cancelled(); },
  };
  EmbedOptions embed_options;
  embed_options.threads = options_.core_threads;
  if (options_.copy_nonce) embed_options.copy_nonce = options_.copy_nonce();
  std::mutex bases_mu;  // guards marked.basis_blobs and marked.eigenvalues_only
  if (source) {
    // A further copy: the source's layout, as the build that escrowed it
    // made it, and its bases (checked against each patch's shape by core).
    embed_options.layout = &source->patches;
    embed_options.basis_source = [&](size_t patch) -> Result<PatchBasis> {
      PM_ASSIGN_OR_RETURN(std::string bytes, blobs.Get(source->basis_blobs.at(patch)));
      return ParseBasis(bytes);
    };
  }
  const bool cache_off = options_.basis_cache_budget_bytes == 0;
  embed_options.basis_sink = [&](size_t patch, PatchBasis basis) -> Status {
    std::string hash;
    std::optional<int64_t> size;
    if (source) {
      hash = source->basis_blobs.at(patch);  // the same bytes: escrowed once
      size = source->basis_bytes.at(patch);
    } else if (!cache_off) {
      const std::string serialized = SerializeBasis(basis);
      size = static_cast<int64_t>(serialized.size());
      PM_ASSIGN_OR_RETURN(hash, blobs.Put(serialized));
    }
    PatchBasis stub;
    stub.eigenvalues = std::move(basis.eigenvalues);
    stub.null_dimension = basis.null_dimension;
    stub.vectors.resize(0, stub.eigenvalues.size());
    std::lock_guard lock(bases_mu);
    if (marked.basis_blobs.size() <= patch) {
      marked.basis_blobs.resize(patch + 1);
      marked.basis_bytes.resize(patch + 1);
      marked.eigenvalues_only.resize(patch + 1);
      marked.solved.resize(patch + 1, 0);
    }
    marked.basis_blobs[patch] = std::move(hash);
    marked.basis_bytes[patch] = size;
    marked.solved[patch] = 1;
    marked.eigenvalues_only[patch] = std::move(stub);
    return Status::Ok();
  };
  PM_ASSIGN_OR_RETURN(marked.embedded,
                      pointmark::Embed(file.cloud(), key.secret, params, embed_options, progress));
  PM_ASSIGN_OR_RETURN(marked.marked_bytes, file.Serialize(marked.embedded.marked));
  // Only the bytes leave the slot: what runs after it (store, commit, the
  // download) is outside the memory the workers are sized for.
  marked.embedded.marked = PointCloud{};
  call.Report("features", 0);
  if (source) {
    // Derived from the original alone: the source's are ours.
    marked.features_blob = source->features_blob;
    marked.signature_blob = source->signature_blob;
    marked.source_asset_id = source->asset_id;
    call.Report("features", 1);
    return marked;
  }
  PM_ASSIGN_OR_RETURN(marked.features_blob,
                      StoreRegistrationFeatures(blobs, file.cloud(), options_.core_threads));
  // A cloud the shape signature cannot describe (too few voxels at its scale
  // level, say) is still marked; Identify then names it as not indexed.
  Result<std::string> signature =
      StoreIdentifySignature(blobs, file.cloud(), ServerSignatureOptions(options_.core_threads));
  if (signature.ok()) {
    marked.signature_blob = std::move(signature).value();
  } else if (signature.status().code() == StatusCode::kFailedPrecondition) {
    spdlog::warn("no identify signature for the upload {}: {}", file.Describe(),
                 signature.status().ToString());
  } else {
    return signature.status();
  }
  call.Report("features", 1);
  return marked;
}

Status EmbedService::FitCacheBudget(storage::Tx& tx, const std::string& asset_id) {
  return FitBasisCacheBudget(tx, asset_id, options_.basis_cache_budget_bytes);
}

// Writes the marked file and the record (SerializeRecordForEscrow) as blobs,
// each fsync'ed, and returns the asset row naming them and the upload's blob.
Result<storage::NewAsset> EmbedService::StoreBlobs(
    const CallContext& call, const EmbedRequestData& request, CloudFormat format,
    const std::string& input_sha256, const storage::KeyMaterial& key, Marked* marked) {
  storage::BlobStore& blobs = escrow_->blobs();
  call.Report("store", 0);
  storage::NewAsset row;
  if (!request.external_id.empty()) row.external_id = request.external_id;
  row.name = request.name;
  row.recipient = request.recipient;
  row.input_format = std::string(CloudFormatName(format));
  row.input_sha256 = input_sha256;
  row.key_name = key.name;
  row.key_version = key.version;
  row.params_json = ParamsToJson(marked->embedded.record.params).dump();
  row.distortion_json = DistortionToJson(marked->embedded.distortion).dump();
  row.point_count = marked->points;
  row.patch_count = static_cast<int64_t>(marked->embedded.record.patches.size());
  if (const auto& nonce = marked->embedded.record.copy_nonce) {
    row.copy_nonce = ToHex(*nonce);
  }
  row.original_blob = std::move(marked->original_blob);
  PM_ASSIGN_OR_RETURN(row.marked_blob, blobs.Put(marked->marked_bytes));
  PM_ASSIGN_OR_RETURN(std::string record_bytes, SerializeRecordForEscrow(marked->embedded.record));
  PM_ASSIGN_OR_RETURN(row.record_blob, blobs.Put(record_bytes));
  call.Report("store", 0.5);
  return row;
}

// One transaction: the asset row, its cache rows and the audit entry, if the
// caller's token is still valid (RequireNotRevoked). When a
// concurrent Embed with the same external id and bytes created the asset
// first, returns its marked copy, not ours (reused; ours stays unreferenced).
Result<EmbedOutcome> EmbedService::Commit(const CallContext& call, const storage::NewAsset& row,
                                          Marked marked) {
  EmbedOutcome out;
  out.format = row.input_format;
  bool created = false;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_RETURN_IF_ERROR(RequireNotRevoked(tx, call.caller));
    PM_ASSIGN_OR_RETURN(storage::CreateAssetResult result, tx.assets().Create(row));
    created = result.created;
    if (created) {
      bool cached = false;
      for (size_t i = 0; i < marked.basis_blobs.size(); ++i) {
        if (marked.basis_blobs[i].empty()) continue;  // the cache is off
        PM_RETURN_IF_ERROR(tx.assets().PutPatchCache(result.asset.id, static_cast<int64_t>(i),
                                                     marked.basis_blobs[i], marked.basis_bytes[i]));
        cached = true;
      }
      if (cached) PM_RETURN_IF_ERROR(FitCacheBudget(tx, result.asset.id));
      PM_RETURN_IF_ERROR(tx.assets().PutDerived(
          result.asset.id, storage::DerivedKind::kRegistrationFeatures, marked.features_blob));
      if (marked.signature_blob) {
        PM_RETURN_IF_ERROR(tx.assets().PutDerived(
            result.asset.id, storage::DerivedKind::kIdentifySignature, *marked.signature_blob));
      }
    }
    PM_ASSIGN_OR_RETURN(out.asset, LoadAssetView(tx, std::move(result.asset)));
    return tx.audit()
        .Append({call.caller.token_id, "Embed", out.asset.asset.id, created ? "OK" : "OK reused"})
        .status();
  }));
  call.Report("store", 1);
  if (created) {
    out.source_copy_id = marked.source_asset_id;
    out.marked_bytes = std::move(marked.marked_bytes);
  } else {
    out.reused = true;
    PM_ASSIGN_OR_RETURN(out.marked_bytes, escrow_->blobs().Get(out.asset.asset.marked_blob));
  }
  return out;
}

}  // namespace pointmark::server
