// PCD v0.7 files (the Point Cloud Library's format) as parsed by CloudFile:
// DATA ascii, binary (point records) and binary_compressed (the fields stored
// column by column, LZF-compressed, after a compressed and an uncompressed
// size, both uint32 little-endian).
//
// A field named rgb (float or integer, 4 bytes, packed 0x00RRGGBB) or rgba
// (0xAARRGGBB) is exposed as colors 0..255; writing colors back keeps the top
// byte. Binary values are little-endian, as PCL writes them on x86.
//
// Internal to cloud_io; callers use CloudFile (core/io/cloud_io.h), which checks
// the replacement cloud (point count, finite values) before Serialize().
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "base/status.h"
#include "core/geometry/point_cloud.h"
#include "core/io/cloud_format.h"
#include "core/io/cloud_io_scalar.h"

namespace pointmark {

class PcdFile {
 public:
  static Result<PcdFile> Parse(std::string_view bytes, const CloudReadOptions& options);
  // DATA binary with float x y z and, when colored, a float rgb field.
  static Result<std::string> SerializeNew(const PointCloud& cloud);

  const PointCloud& cloud() const { return cloud_; }
  std::string Describe() const;
  // `replacement` has cloud().size() finite points; its colors are used when
  // both it and the file have colors. Keeps the DATA mode; binary_compressed
  // output is recompressed only when some value changed.
  Result<std::string> Serialize(const PointCloud& replacement) const;

 private:
  enum class Data { kAscii, kBinary, kBinaryCompressed };
  struct Field {
    std::string name;
    cloud_io::ScalarType type = cloud_io::ScalarType::kFloat32;
    int size = 4;
    int count = 1;
    size_t offset = 0;  // within a point record
  };

  PcdFile() = default;
  Status ParseHeader();
  Status CheckPointCount(size_t data_bytes, const CloudReadOptions& options) const;
  Status ParseAscii(const CloudReadOptions& options);
  Status ParseBinary(const CloudReadOptions& options);
  Status ParseCompressed(const CloudReadOptions& options);
  // Loads positions and colors from `data`, where the value of field f for point
  // i is at FieldBase(f) + i * FieldStep(f); `place` turns an offset in `data`
  // into a description for errors.
  template <typename Place>
  Status LoadBinaryValues(const char* data, Place&& place);
  size_t FieldBase(int field) const;
  size_t FieldStep(int field) const;
  // Writes replacement values into `data` (laid out as for LoadBinaryValues);
  // sets *changed when any byte differs.
  Status StoreBinaryValues(const PointCloud& replacement, char* data, bool* changed) const;
  Result<std::string> SerializeAscii(const PointCloud& replacement) const;
  // Calls on_line(point, words, line_number) for each point line of an ascii
  // body after checking its number of values; checks the number of lines.
  template <typename OnLine>
  Status WalkAsciiLines(OnLine&& on_line) const;

  std::string bytes_;
  Data data_ = Data::kAscii;
  size_t data_offset_ = 0;  // first byte after the DATA line
  int64_t header_lines_ = 0;
  std::vector<Field> fields_;
  size_t stride_ = 0;  // bytes per point record
  size_t values_per_point_ = 0;
  uint64_t width_ = 0;
  uint64_t height_ = 1;
  uint64_t points_ = 0;
  int64_t points_line_ = 0;    // header line that fixes the point count
  int64_t fields_line_ = 0;    // header line of FIELDS
  int xyz_[3] = {-1, -1, -1};  // field indices
  int rgb_ = -1;
  std::string columns_;  // binary_compressed: the decompressed data
  size_t trailing_ = 0;  // binary_compressed: offset in bytes_ after the LZF block
  PointCloud cloud_;
};

}  // namespace pointmark
