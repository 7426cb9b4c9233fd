// The escrow's copy of an asset's registration features (the original's
// global-registration descriptors, core/record_io.h SerializeFeatures): made
// at Embed, read at Verify so that a suspect in an unknown pose costs only its
// own descriptors. Assets embedded before the features existed (schema v1),
// and features whose blob is lost or damaged, are derived again from the
// original; the caller records the new blob (DerivedKind::kRegistrationFeatures)
// in the transaction of its claim, so the next call reads it.
//
// The same holds for the identify signature (core/identify/asset_signature.h,
// DerivedKind::kIdentifySignature): made at Embed, read by IdentifyService,
// which derives it again for older assets and damaged blobs. The readers of
// an asset's own escrowed blobs that Verify and Identify share
// (ReadEscrowedBlob, ParseOriginal) and their parse of the suspect
// (ParseSuspect) are here too.
//
// Thread safety: the functions are reentrant; BlobStore is thread-safe.
#pragma once

#include <optional>
#include <string>

#include "base/status.h"
#include "core/extract/global_registration.h"
#include "core/geometry/point_cloud.h"
#include "core/identify/asset_signature.h"
#include "core/io/cloud_io.h"
#include "server/call_context.h"
#include "storage/asset_store.h"
#include "storage/blob_store.h"

namespace pointmark::server {

// One of the escrow's own blobs of `asset` (`what`: "original", "record"):
// any failure is data loss on our side (kDataLoss naming the asset), never
// the caller's kNotFound or kInvalidArgument.
Result<std::string> ReadEscrowedBlob(storage::BlobStore& blobs, const storage::Asset& asset,
                                     const std::string& hash, std::string_view what);

// The escrowed original of `asset` (its file's bytes), parsed; kDataLoss when
// it does not parse. It was accepted at Embed, so a limit lowered since must
// not stop its use: it is read with the default options.
Result<CloudFile> ParseOriginal(const storage::Asset& asset, std::string bytes);

// A caller's upload (Verify, Identify, Trace) parsed under the call's worker
// slot, at most `max_points` points (kResourceExhausted beyond), with parse
// progress reported; `bytes` is released once parsed, so the slot holds one
// copy of the cloud.
Result<CloudFile> ParseSuspect(const CallContext& call, std::string bytes, CloudFormat format,
                               int64_t max_points);

// Computes the features of `original` (default options) with its own-surface
// reference (AddOwnSurfaceReference, on `threads` threads, 0 = all cores)
// and writes their blob. Returns the blob's hash.
Result<std::string> StoreRegistrationFeatures(storage::BlobStore& blobs, const PointCloud& original,
                                              int threads);

struct LoadedFeatures {
  OriginalFeatures features;
  // Set when the features were derived here: the blob to record for the asset.
  std::optional<std::string> new_blob;
  // Why they were derived ("registration features missing, derived from the
  // original"); empty when read from the escrow.
  std::string note;
};

// The features named by `blob_hash` (the asset's derived row, if any), or,
// when there is none or its blob is unreadable, damaged or made with other
// options, derived from `original` and written as a new blob. Features
// escrowed without the own-surface reference (format version 1) get it
// added, and are written as a new blob too.
Result<LoadedFeatures> LoadRegistrationFeatures(storage::BlobStore& blobs,
                                                const std::optional<std::string>& blob_hash,
                                                const PointCloud& original, int threads);

// The signature options of the server: core's defaults, computed on
// `core_threads` threads (0 = all cores). Embed and IdentifyService use these.
SignatureOptions ServerSignatureOptions(int core_threads);

// Computes the identify signature of `original` with `options` and writes its
// blob (SerializeSignature). Returns the blob's hash. kFailedPrecondition when
// the asset cannot be identified by shape (too few points, collinear or
// coplanar, mostly duplicates: the message says which).
Result<std::string> StoreIdentifySignature(storage::BlobStore& blobs, const PointCloud& original,
                                           const SignatureOptions& options);

}  // namespace pointmark::server
