#include "server/asset_features.h"

#include <spdlog/spdlog.h>

#include "core/record_io.h"
#include "core/watermark.h"

namespace pointmark::server {

Result<std::string> ReadEscrowedBlob(storage::BlobStore& blobs, const storage::Asset& asset,
                                     const std::string& hash, std::string_view what) {
  Result<std::string> bytes = blobs.Get(hash);
  if (!bytes.ok()) {
    return DataLoss("escrowed " + std::string(what) + " of asset " + asset.id +
                    " is unreadable: " + bytes.status().ToString());
  }
  return bytes;
}

Result<CloudFile> ParseOriginal(const storage::Asset& asset, std::string bytes) {
  PM_ASSIGN_OR_RETURN(CloudFormat format, ResolveCloudFormat(asset.input_format, "", bytes));
  Result<CloudFile> original = CloudFile::Parse(bytes, format);
  if (!original.ok()) {
    return DataLoss("escrowed original of asset " + asset.id +
                    " does not parse: " + original.status().ToString());
  }
  return original;
}

Result<CloudFile> ParseSuspect(const CallContext& call, std::string bytes, CloudFormat format,
                               int64_t max_points) {
  call.Report("parse", 0);
  CloudReadOptions read_options{.max_points = max_points};
  PM_ASSIGN_OR_RETURN(CloudFile suspect, CloudFile::Parse(bytes, format, read_options));
  bytes.clear();
  bytes.shrink_to_fit();
  call.Report("parse", 1, suspect.Describe());
  return suspect;
}

Result<std::string> StoreRegistrationFeatures(storage::BlobStore& blobs, const PointCloud& original,
                                              int threads) {
  PM_ASSIGN_OR_RETURN(OriginalFeatures features,
                      ComputeEscrowedFeatures(original.positions, threads));
  return blobs.Put(SerializeFeatures(features, GlobalRegistrationOptions()));
}

Result<LoadedFeatures> LoadRegistrationFeatures(storage::BlobStore& blobs,
                                                const std::optional<std::string>& blob_hash,
                                                const PointCloud& original, int threads) {
  const GlobalRegistrationOptions options;
  LoadedFeatures out;
  std::string problem = "missing";
  if (blob_hash) {
    Result<std::string> bytes = blobs.Get(*blob_hash);
    Result<OriginalFeatures> parsed =
        bytes.ok() ? ParseFeatures(*bytes, options) : Result<OriginalFeatures>(bytes.status());
    if (parsed.ok()) {
      out.features = std::move(parsed).value();
      if (out.features.own_surface_offsets.rows() == original.size()) return out;
      // Escrowed before the reference was kept (or by other rules): add it once.
      PM_RETURN_IF_ERROR(AddOwnSurfaceReference(original.positions, threads, &out.features));
      PM_ASSIGN_OR_RETURN(out.new_blob, blobs.Put(SerializeFeatures(out.features, options)));
      out.note = "own-surface reference added to the registration features";
      return out;
    }
    problem = parsed.status().code() == StatusCode::kFailedPrecondition ? "made with other options"
                                                                        : "unreadable";
    spdlog::warn("registration features blob {}: {}", *blob_hash, parsed.status().ToString());
  }
  PM_ASSIGN_OR_RETURN(out.features, ComputeEscrowedFeatures(original.positions, threads));
  PM_ASSIGN_OR_RETURN(std::string hash, blobs.Put(SerializeFeatures(out.features, options)));
  out.new_blob = std::move(hash);
  out.note = "registration features " + problem + ", derived from the original";
  return out;
}

SignatureOptions ServerSignatureOptions(int core_threads) {
  SignatureOptions options;
  options.threads = core_threads;
  return options;
}

Result<std::string> StoreIdentifySignature(storage::BlobStore& blobs, const PointCloud& original,
                                           const SignatureOptions& options) {
  PM_ASSIGN_OR_RETURN(AssetSignature signature, ComputeAssetSignature(original.positions, options));
  PM_ASSIGN_OR_RETURN(std::string bytes, SerializeSignature(signature));
  return blobs.Put(bytes);
}

}  // namespace pointmark::server
