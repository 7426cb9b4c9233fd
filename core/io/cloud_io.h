// Reading and writing point-cloud files: PLY (ascii, binary_little_endian,
// binary_big_endian), XYZ/TXT (whitespace separated, optional extra columns)
// and PCD v0.7 (ascii, binary, binary_compressed).
//
// A CloudFile keeps everything the input held besides x, y, z (other vertex
// properties such as normals, colors, intensity, scalar_* fields; other
// elements such as faces; comments and obj_info), so that Serialize() writes
// the same file with only the positions (and, if asked, the colors) replaced:
// same format, encoding, property order and types; coordinates are written in
// the input's scalar type.
//
// Errors are StatusCode::kInvalidArgument with the place named: a line number
// for text, a byte offset for binary data. Counts are checked against the bytes
// that remain before anything is allocated. Non-finite coordinates and empty
// clouds are errors.
//
// Thread safety: CloudFile is an immutable value once parsed; const methods may
// be called concurrently.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_format.h"

namespace pointmark {

class CloudFile {
 public:
  // Parses `bytes` as `format`. The returned file owns a copy of what it
  // needs; `bytes` may be discarded.
  static Result<CloudFile> Parse(std::string_view bytes, CloudFormat format,
                                 const CloudReadOptions& options = {});

  CloudFile(CloudFile&&) noexcept;
  CloudFile& operator=(CloudFile&&) noexcept;
  CloudFile(const CloudFile&);
  CloudFile& operator=(const CloudFile&);
  ~CloudFile();

  CloudFormat format() const;
  // Positions (always) and colors (when the file has red/green/blue vertex
  // properties, in the file's scale) as doubles.
  const PointCloud& cloud() const;
  // One line describing the file, e.g. "ply binary_little_endian, 34835
  // vertices (x y z nx ny nz), 1 other element".
  std::string Describe() const;

  // The file's bytes with positions replaced by `replacement.positions` and,
  // when the file has colors and `replacement` has them, colors replaced too
  // (rounded and clamped to the channel's type). `replacement` must have the
  // same number of points as cloud(). Everything else is copied unchanged.
  Result<std::string> Serialize(const PointCloud& replacement) const;

 private:
  struct Impl;
  explicit CloudFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes a fresh cloud (positions as float, colors as uchar when present) in
// `format`; PLY is binary_little_endian, PCD is binary. For attack outputs and
// generated clouds whose point count differs from any input.
Result<std::string> SerializeNewCloud(const PointCloud& cloud, CloudFormat format);

// Whole-file helpers. ReadCloudFile detects the format with DetectCloudFormat.
Result<std::string> ReadFileToString(const std::string& path);
Status WriteStringToFile(const std::string& path, std::string_view bytes);
Result<CloudFile> ReadCloudFile(const std::string& path, const CloudReadOptions& options = {});

// A whole file read once into a read-only buffer, for large inputs (escrow
// records). Unlike a std::string's, the memory is a private mapping advised
// to use transparent huge pages: every fresh 4 KiB page costs a page fault,
// and on virtual machines those cost more than reading the data (a 30 MB
// record: ~180 ms into a std::string, 5-20 ms this way, measured on the
// project's VM). Where huge pages are unavailable it is an ordinary mapping.
// Errors as ReadFileToString; kInternal when the file grows while being read.
class FileBuffer {
 public:
  static Result<FileBuffer> Read(const std::string& path);

  FileBuffer(FileBuffer&& other) noexcept;
  FileBuffer& operator=(FileBuffer&& other) noexcept;
  FileBuffer(const FileBuffer&) = delete;
  FileBuffer& operator=(const FileBuffer&) = delete;
  ~FileBuffer();

  std::string_view bytes() const;

 private:
  FileBuffer() = default;
  void* data_ = nullptr;  // the mapping (null when empty or for fallback_)
  size_t mapped_ = 0;     // its length
  size_t size_ = 0;       // bytes of the file in it
  std::string fallback_;  // the contents of a non-regular file (pipe, device)
};

}  // namespace pointmark
