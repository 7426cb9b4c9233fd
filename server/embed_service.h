// EmbedService: watermark one uploaded cloud and escrow everything Verify
// needs. No gRPC here; the handler (grpc_services.h) streams bytes in and out.
//
// Embed, in order:
//  1. Idempotency: an asset with the same external_id and the same input
//     bytes (SHA-256) is returned as stored (reused = true, its marked bytes
//     read back from the blob store), without marking again; the same
//     external_id with other bytes is kAlreadyExists.
//  2. The primary version of the key (default "default").
//  3. Under a WorkLimiter slot: parse (max_points), core Embed, serialize the
//     marked cloud in the input's format. Core hands each patch's basis to a
//     sink that writes its eigenvector-cache blob (SerializeBasis, float32)
//     at once, so all bases are never in memory together.
//  4. Blobs, each fsync'ed: the input bytes, the marked bytes and the record
//     (SerializeRecordForEscrow: the eigenvalues but no eigenvectors).
//  5. One transaction: asset row, cache rows, audit entry. Blobs left behind by
//     a failure are unreferenced and collected by the escrow's GC.
//
// Thread safety: Embed may be called from many threads at once.
#pragma once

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
};

class EmbedService {
 public:
  // Pointers are not owned and must outlive the service.
  EmbedService(storage::Escrow* escrow, WorkLimiter* limiter, ServiceOptions options);

  Result<EmbedOutcome> Embed(const CallContext& call, const EmbedRequestData& request,
                             std::string bytes);

 private:
  Result<EmbedOutcome> Reuse(const CallContext& call, const storage::Asset& stored);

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
