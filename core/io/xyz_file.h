// XYZ/TXT point files as parsed by CloudFile: one point per line, x y z first,
// separated by spaces or tabs; any further columns are kept as opaque text;
// '#' comment lines and blank lines are kept in place.
//
// Extra columns are never read as colors: a 6-column row could be colors, normals
// or anything else, and guessing wrong would rewrite data the user did not mean
// to change. So an XYZ cloud has no colors, and Serialize() ignores replacement
// colors.
//
// Internal to cloud_io; callers use CloudFile (core/io/cloud_io.h), which checks
// the replacement cloud (point count, finite values) before Serialize().
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_format.h"

namespace pointmark {

class XyzFile {
 public:
  static Result<XyzFile> Parse(std::string_view bytes, const CloudReadOptions& options);
  // "x y z" lines with float precision, plus "r g b" as integers when colored.
  static Result<std::string> SerializeNew(const PointCloud& cloud);

  const PointCloud& cloud() const { return cloud_; }
  std::string Describe() const;
  // Rewrites the first three columns of each point line; unchanged values keep
  // their text. Coordinates are printed as doubles (shortest exact form).
  Result<std::string> Serialize(const PointCloud& replacement) const;

 private:
  XyzFile() = default;

  std::string bytes_;
  PointCloud cloud_;
  int64_t min_columns_ = 0;
  int64_t max_columns_ = 0;
};

}  // namespace pointmark
