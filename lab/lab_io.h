// File plumbing shared by the lab CLI's commands.
#pragma once

#include <string>

#include "core/cloud_io.h"
#include "core/status.h"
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

// Parses "auto|pca|icp|affine|none".
Result<RegistrationMode> ParseRegistrationMode(const std::string& name);
// Parses "keyed|paper".
Result<PrngMode> ParsePrngMode(const std::string& name);

}  // namespace pointmark::lab
