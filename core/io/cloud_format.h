// The cloud file formats pointmark reads and writes, their names, and the
// limits a reader enforces. Every layer (lab, server, client) parses and
// prints format names through these functions.
#pragma once

#include <cstdint>
#include <string_view>

#include "base/status.h"

namespace pointmark {

enum class CloudFormat { kPly, kXyz, kPcd };

// "ply", "xyz", "pcd".
std::string_view CloudFormatName(CloudFormat format);

// The inverse of CloudFormatName; "txt" is accepted as XYZ. Any other name is
// kInvalidArgument naming the accepted ones.
Result<CloudFormat> ParseCloudFormat(std::string_view name);

// Guesses the format from a file name's extension (.ply, .xyz, .txt, .pcd),
// then from the first bytes ("ply\n", "# .PCD" / "VERSION"), else XYZ.
CloudFormat DetectCloudFormat(std::string_view file_name, std::string_view head);

// `name` when it is not empty (ParseCloudFormat), else DetectCloudFormat on
// `file_name` and the first bytes of `bytes`.
Result<CloudFormat> ResolveCloudFormat(std::string_view name, std::string_view file_name,
                                       std::string_view bytes);

struct CloudReadOptions {
  // Refuse clouds with more points than this (kResourceExhausted).
  // Default: 50,000,000.
  int64_t max_points = 50'000'000;
  // Refuse a point record (a PLY vertex's scalars, a PCD point's fields) longer
  // than this, before anything is allocated (kResourceExhausted). Default 1024
  // bytes: 128 doubles, far more than any scanner writes.
  int64_t max_point_bytes = 1024;
  // Refuse binary_compressed PCD data that would decompress to more than this
  // many times the file's size (kResourceExhausted), so that the memory a read
  // takes is bounded by its input. LZF gains 1-4x on real point data; a
  // crafted stream can gain 88x. Default 16.
  int64_t max_expansion = 16;
};

}  // namespace pointmark
