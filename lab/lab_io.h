// File plumbing shared by the lab CLI's commands.
#pragma once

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

}  // namespace pointmark::lab
