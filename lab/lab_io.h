// File plumbing shared by the lab CLI's commands.
#pragma once

#include <optional>
#include <string>

#include "base/status.h"
#include "core/io/cloud_io.h"
#include "core/watermark.h"

namespace pointmark::lab {

// Reads a secret key file: its bytes, as they are (no trimming). Empty is an error.
Result<SecretKey> ReadKeyFile(const std::string& path);

// Writes `cloud` to `path`. When `source` has the same number of points and
// `same_order` holds, the output keeps every other property of the source
// (CloudFile::Serialize) in the source's format; otherwise a fresh file in the
// format of `path`'s extension.
Status WriteCloud(const std::string& path, const PointCloud& cloud, const CloudFile& source,
                  bool same_order);

// The registration features file kept next to a record (docs/record-format.md):
// RECORD.features.
std::string FeaturesPath(const std::string& record_path);

// The original's registration features (default options) with its
// own-surface reference, serialized (SerializeFeatures). Depends on the
// original alone, so embed computes it beside the eigen stage. `threads` as
// --threads (0 = all cores).
Result<std::string> SerializedFeaturesOf(const PointCloud& original, int threads);

// Writes serialized features to FeaturesPath(record_path), through a
// temporary file renamed when complete.
Status WriteFeaturesFile(const std::string& record_path, const std::string& features);

// The features next to `record_path`: nullopt when there is no such file or
// it was made with other options (the caller computes them); an error for a
// corrupt file, naming it.
Result<std::optional<OriginalFeatures>> ReadFeaturesFile(const std::string& record_path);

}  // namespace pointmark::lab
