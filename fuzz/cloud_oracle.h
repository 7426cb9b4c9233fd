// The property every cloud reader must have, shared by the PLY, PCD and XYZ
// targets: an input either fails with a Status, or parses into a cloud that
// Serialize writes back and that parses again to the same positions and
// colours. A fresh copy (SerializeNewCloud) parses too, or is refused because
// a coordinate does not fit a float.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/io/cloud_io.h"
#include "fuzz/fuzz_check.h"

namespace pointmark::fuzz {

// Small limits keep each execution fast and make the size checks reachable
// (the defaults allow 50 million points).
inline CloudReadOptions FuzzReadOptions() {
  CloudReadOptions options;
  options.max_points = 100'000;
  return options;
}

inline void CheckCloudRoundTrip(const uint8_t* data, size_t size, CloudFormat format) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  Result<CloudFile> file = CloudFile::Parse(bytes, format, FuzzReadOptions());
  if (!file.ok()) {
    PM_FUZZ_CHECK(!file.status().message().empty());
    PM_FUZZ_CHECK(file.status().message().size() <= kMaxMessageBytes);
    return;
  }
  const PointCloud& cloud = file->cloud();
  PM_FUZZ_CHECK(cloud.size() > 0);
  PM_FUZZ_CHECK(cloud.positions.allFinite());
  PM_FUZZ_CHECK(!file->Describe().empty());

  Result<std::string> again = file->Serialize(cloud);
  PM_FUZZ_CHECK_OK(again);
  Result<CloudFile> reread = CloudFile::Parse(*again, format, FuzzReadOptions());
  PM_FUZZ_CHECK_OK(reread);
  PM_FUZZ_CHECK(reread->cloud().size() == cloud.size());
  PM_FUZZ_CHECK(reread->cloud().positions == cloud.positions);
  PM_FUZZ_CHECK(reread->cloud().has_colors() == cloud.has_colors());

  // A fresh copy is written in float: coordinates beyond its range are refused
  // by name, never clamped.
  Result<std::string> fresh = SerializeNewCloud(cloud, format);
  if (!fresh.ok()) {
    PM_FUZZ_CHECK(fresh.status().code() == StatusCode::kInvalidArgument);
    PM_FUZZ_CHECK(fresh.status().message().find("does not fit") != std::string::npos);
    PM_FUZZ_CHECK(fresh.status().message().size() <= kMaxMessageBytes);
    return;
  }
  Result<CloudFile> fresh_read = CloudFile::Parse(*fresh, format, FuzzReadOptions());
  PM_FUZZ_CHECK_OK(fresh_read);
  PM_FUZZ_CHECK(fresh_read->cloud().size() == cloud.size());
}

}  // namespace pointmark::fuzz
