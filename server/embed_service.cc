#include "server/embed_service.h"

#include <algorithm>
#include <mutex>

#include "core/record_io.h"
#include "core/report_json.h"
#include "storage/crypto.h"

namespace pointmark::server {

Result<std::string> SerializeRecordForEscrow(const EmbedRecord& record) {
  EmbedRecord copy;
  copy.params = record.params;
  copy.frame = record.frame;
  copy.diagonal = record.diagonal;
  copy.point_count = record.point_count;
  copy.original_digest = record.original_digest;
  copy.marked_digest = record.marked_digest;
  copy.patches = record.patches;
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

Result<EmbedOutcome> EmbedService::Reuse(const CallContext& call, const storage::Asset& stored) {
  EmbedOutcome out;
  out.reused = true;
  out.format = stored.input_format;
  PM_ASSIGN_OR_RETURN(out.marked_bytes, escrow_->blobs().Get(stored.marked_blob));
  // Returning a stored asset reveals it: audited like a fresh Embed.
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(auto asset, tx.assets().Get(stored.id));
    PM_ASSIGN_OR_RETURN(out.asset, LoadAssetView(tx, std::move(asset)));
    return tx.audit().Append({call.caller.token_id, "Embed", stored.id, "OK reused"}).status();
  }));
  return out;
}

Result<EmbedOutcome> EmbedService::Embed(const CallContext& call, const EmbedRequestData& request,
                                         std::string bytes) {
  PM_RETURN_IF_ERROR(request.params.Validate());
  PM_ASSIGN_OR_RETURN(CloudFormat format, ResolveCloudFormat(request.format, request.name, bytes));
  const std::string key_name =
      request.key_name.empty() ? options_.default_key_name : request.key_name;
  const std::string input_sha256 = storage::Sha256Hex(bytes);

  if (!request.external_id.empty()) {
    std::optional<storage::Asset> stored;
    PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
      PM_ASSIGN_OR_RETURN(stored, tx.assets().FindByExternalId(request.external_id));
      return Status::Ok();
    }));
    if (stored.has_value()) {
      if (stored->input_sha256 != input_sha256) {
        return AlreadyExists("external id '" + request.external_id + "' already names asset " +
                             stored->id + " with different input bytes");
      }
      return Reuse(call, *stored);
    }
  }

  storage::KeyMaterial key;
  PM_RETURN_IF_ERROR(escrow_->WithReadTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(key, tx.keys().GetPrimaryKeyMaterial(key_name));
    return Status::Ok();
  }));

  // The heavy part, bounded by the limiter. Each patch's basis goes to its
  // cache blob as soon as core has it (so memory holds one basis per worker);
  // the record keeps only its eigenvalues.
  storage::BlobStore& blobs = escrow_->blobs();
  std::mutex bases_mu;
  std::vector<std::string> basis_blobs;
  std::vector<PatchBasis> eigenvalues_only;
  std::string original_blob;
  std::string marked_bytes;
  EmbedResult embedded;
  int64_t points = 0;
  {
    PM_ASSIGN_OR_RETURN(WorkLimiter::Slot slot,
                        limiter_->Acquire([&] { return call.Cancelled(); }, call.deadline));
    call.Report("parse", 0);
    CloudReadOptions read_options{.max_points = options_.max_points};
    PM_ASSIGN_OR_RETURN(CloudFile file, CloudFile::Parse(bytes, format, read_options));
    // The parsed file owns a copy of the input: escrow the upload now and drop
    // it, so the eigen stage does not hold two whole copies of the cloud. If a
    // later step fails, the blob is unreferenced and garbage collection takes it.
    PM_ASSIGN_OR_RETURN(original_blob, blobs.Put(bytes));
    bytes.clear();
    bytes.shrink_to_fit();
    points = file.cloud().size();
    call.Report("parse", 1, file.Describe());
    Progress progress{
        .report = [&](std::string_view stage, double f) { call.Report(stage, f); },
        .cancelled = [&] { return call.Cancelled(); },
    };
    EmbedOptions embed_options;
    embed_options.threads = options_.core_threads;
    embed_options.basis_sink = [&](size_t patch, PatchBasis basis) -> Status {
      PM_ASSIGN_OR_RETURN(std::string hash, blobs.Put(SerializeBasis(basis)));
      PatchBasis stub;
      stub.eigenvalues = std::move(basis.eigenvalues);
      stub.null_dimension = basis.null_dimension;
      stub.vectors.resize(0, stub.eigenvalues.size());
      std::lock_guard lock(bases_mu);
      if (basis_blobs.size() <= patch) {
        basis_blobs.resize(patch + 1);
        eigenvalues_only.resize(patch + 1);
      }
      basis_blobs[patch] = std::move(hash);
      eigenvalues_only[patch] = std::move(stub);
      return Status::Ok();
    };
    PM_ASSIGN_OR_RETURN(embedded, pointmark::Embed(file.cloud(), key.secret, request.params,
                                                   embed_options, progress));
    PM_ASSIGN_OR_RETURN(marked_bytes, file.Serialize(embedded.marked));
  }
  if (call.Cancelled()) return Cancelled("cancelled before storing");
  const size_t patch_count = embedded.record.patches.size();
  if (basis_blobs.size() != patch_count ||
      std::any_of(basis_blobs.begin(), basis_blobs.end(), [](auto& h) { return h.empty(); })) {
    return Internal("core returned " + std::to_string(patch_count) + " patches but " +
                    std::to_string(basis_blobs.size()) + " bases");
  }
  embedded.record.bases = std::move(eigenvalues_only);

  call.Report("store", 0);
  storage::NewAsset row;
  if (!request.external_id.empty()) row.external_id = request.external_id;
  row.name = request.name;
  row.recipient = request.recipient;
  row.input_format = std::string(CloudFormatName(format));
  row.input_sha256 = input_sha256;
  row.key_name = key.name;
  row.key_version = key.version;
  row.params_json = ParamsToJson(embedded.record.params).dump();
  row.distortion_json = DistortionToJson(embedded.distortion).dump();
  row.point_count = points;
  row.original_blob = std::move(original_blob);
  PM_ASSIGN_OR_RETURN(row.marked_blob, blobs.Put(marked_bytes));
  PM_ASSIGN_OR_RETURN(std::string record_bytes, SerializeRecordForEscrow(embedded.record));
  PM_ASSIGN_OR_RETURN(row.record_blob, blobs.Put(record_bytes));
  call.Report("store", 0.5);

  EmbedOutcome out;
  out.format = row.input_format;
  bool created = false;
  PM_RETURN_IF_ERROR(escrow_->WithTransaction([&](storage::Tx& tx) -> Status {
    PM_ASSIGN_OR_RETURN(storage::CreateAssetResult result, tx.assets().Create(row));
    created = result.created;
    if (created) {
      for (size_t i = 0; i < basis_blobs.size(); ++i) {
        PM_RETURN_IF_ERROR(
            tx.assets().PutPatchCache(result.asset.id, static_cast<int64_t>(i), basis_blobs[i]));
      }
    }
    PM_ASSIGN_OR_RETURN(out.asset, LoadAssetView(tx, std::move(result.asset)));
    return tx.audit()
        .Append({call.caller.token_id, "Embed", out.asset.asset.id, created ? "OK" : "OK reused"})
        .status();
  }));
  call.Report("store", 1);
  if (created) {
    out.marked_bytes = std::move(marked_bytes);
  } else {
    // A concurrent Embed with the same external id and bytes won the race:
    // return its marked copy, not ours (ours stays unreferenced for GC).
    out.reused = true;
    PM_ASSIGN_OR_RETURN(out.marked_bytes, blobs.Get(out.asset.asset.marked_blob));
  }
  return out;
}

}  // namespace pointmark::server
