// The escrow's copy of an asset's registration features (the original's
// global-registration descriptors, core/record_io.h SerializeFeatures): made
// at Embed, read at Verify so that a suspect in an unknown pose costs only its
// own descriptors. Assets embedded before the features existed (schema v1),
// and features whose blob is lost or damaged, are derived again from the
// original; the caller records the new blob (DerivedKind::kRegistrationFeatures)
// in the transaction of its claim, so the next call reads it.
//
// Thread safety: the functions are reentrant; BlobStore is thread-safe.
#pragma once

#include <optional>
#include <string>

#include "base/status.h"
#include "core/extract/global_registration.h"
#include "core/geometry/point_cloud.h"
#include "storage/blob_store.h"

namespace pointmark::server {

// Computes the features of `original` (default options) and writes their blob.
// Returns the blob's hash.
Result<std::string> StoreRegistrationFeatures(storage::BlobStore& blobs,
                                              const PointCloud& original);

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
// options, derived from `original` and written as a new blob.
Result<LoadedFeatures> LoadRegistrationFeatures(storage::BlobStore& blobs,
                                                const std::optional<std::string>& blob_hash,
                                                const PointCloud& original);

}  // namespace pointmark::server
