// EmbedService: watermarks one uploaded cloud and escrows everything Verify
// needs. No gRPC here; the handler (grpc_services.h) streams bytes in and out.
//
// Embed takes the request (EmbedRequestData, parameters already defaulted)
// and the uploaded file's bytes, and returns the asset as stored
// (EmbedOutcome) with the marked file in the input's format, every other
// attribute of the file kept. Every Embed makes a copy with a mark of its own
// (a fresh nonce: docs/method.md, "One mark per copy"); a further copy of an
// original already escrowed with the same patching parameters reuses that
// copy's eigenvectors and derived blobs, so only its modulation is new. It is
// idempotent by external id: a retry with the same external id, bytes,
// recipient, key name and parameters returns the stored asset and its marked
// file (reused = true) without marking again, also when two such calls race;
// a request that differs in any of them is kAlreadyExists naming the field.
// Errors:
//   kInvalidArgument     invalid parameters, an unknown format, or a cloud that
//                        does not parse or is too small for the parameters
//   kAlreadyExists       the external id names an asset made from other bytes,
//                        for another recipient, key or parameters
//   kNotFound            no key of the requested name
//   kResourceExhausted   a cloud with more than ServiceOptions::max_points points
//   kCancelled, kDeadlineExceeded, kUnavailable  the call was cancelled, or its
//                        deadline passed or the limiter closed while waiting
//   kInternal            a bug, a storage failure, or an eigen solve that did
//                        not converge
// The asset row, its eigenvector-cache rows, its derived rows (registration
// features and, unless the cloud is too degenerate to describe, the identify
// signature; docs/storage.md) and its audit entry commit in one
// transaction, so a failed Embed creates no asset; blobs it wrote before
// failing stay unreferenced for the escrow's GC. A reused asset is audited too.
//
// Ownership: the escrow and the limiter are not owned and must outlive the
// service. Thread safety: Embed may be called from many threads at once;
// each call holds one WorkLimiter slot while it parses and computes.
#pragma once

#include <optional>
#include <string>

#include "base/status.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"
#include "server/asset_view.h"
#include "server/call_context.h"
#include "server/service_options.h"
#include "server/work_limiter.h"
#include "storage/escrow.h"

namespace pointmark::server {

struct EmbedRequestData {
  std::string name;         // display name; also used to detect the format
  std::string external_id;  // idempotency key; empty = none
  std::string recipient;    // optional
  WatermarkParams params;   // already defaulted (see ParamsFromProto)
  std::string format;       // "ply", "xyz", "pcd"; empty = detect from name/content
  std::string key_name;     // empty = ServiceOptions::default_key_name
};

struct EmbedOutcome {
  AssetView asset;
  bool reused = false;
  std::string format;        // "ply", "xyz", "pcd"
  std::string marked_bytes;  // the marked file, in the input's format
  // The earlier copy of the same original whose eigenvectors this copy reused;
  // empty when they were solved (the original's first copy).
  std::string source_copy_id;
};

class EmbedService {
 public:
  // Pointers are not owned and must outlive the service.
  EmbedService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options);

  Result<EmbedOutcome> Embed(const CallContext& call, const EmbedRequestData& request,
                             std::string bytes);

 private:
  struct Marked;      // what the heavy step produced (embed_service.cc)
  struct SourceCopy;  // an earlier copy whose bases a new copy reuses

  Result<std::optional<SourceCopy>> FindSourceCopy(const std::string& input_sha256,
                                                   const WatermarkParams& params);

  Result<std::optional<storage::Asset>> FindEarlier(const EmbedRequestData& request,
                                                    const std::string& input_sha256);
  Result<EmbedOutcome> Reuse(const CallContext& call, const storage::Asset& stored);
  Result<storage::KeyMaterial> PrimaryKey(const EmbedRequestData& request);
  Result<Marked> Mark(const CallContext& call, const WatermarkParams& params, CloudFormat format,
                      const storage::KeyMaterial& key, const std::optional<SourceCopy>& source,
                      std::string bytes);
  Result<storage::NewAsset> StoreBlobs(const CallContext& call, const EmbedRequestData& request,
                                       CloudFormat format, const std::string& input_sha256,
                                       const storage::KeyMaterial& key, Marked* marked);
  Result<EmbedOutcome> Commit(const CallContext& call, const storage::NewAsset& row, Marked marked);
  // The new asset's cache counts as used now; the budget is applied.
  Status FitCacheBudget(storage::Tx& tx, const std::string& asset_id);

  storage::Escrow* escrow_;
  WorkLimiter* limiter_;
  ServiceOptions options_;
};

// The record as escrowed: every field, and per patch the eigenvalues and null
// dimension but no eigenvectors (0-row vectors), so a lost cache blob can be
// recomputed and checked against the eigenvalues found at embedding. The
// vectors live in the per-patch cache blobs; Verify puts them back.
Result<std::string> SerializeRecordForEscrow(const EmbedRecord& record);

}  // namespace pointmark::server
