// PLY files (ascii, binary_little_endian, binary_big_endian) as parsed by
// CloudFile: the header model plus the original bytes, so that Serialize()
// rewrites only the x, y, z (and color) values of the vertex element.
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

class PlyFile {
 public:
  static Result<PlyFile> Parse(std::string_view bytes, const CloudReadOptions& options);
  // Binary little-endian PLY, float x y z and uchar red green blue when colored.
  static Result<std::string> SerializeNew(const PointCloud& cloud);

  const PointCloud& cloud() const { return cloud_; }
  std::string Describe() const;
  // `replacement` has cloud().size() finite points; its colors are used when
  // both it and the file have colors.
  Result<std::string> Serialize(const PointCloud& replacement) const;

 private:
  enum class Encoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
  struct Property {
    std::string name;
    cloud_io::ScalarType type = cloud_io::ScalarType::kFloat32;  // item type for lists
    bool is_list = false;
    cloud_io::ScalarType count_type = cloud_io::ScalarType::kUint8;  // lists only
  };
  struct Element {
    std::string name;
    uint64_t count = 0;
    std::vector<Property> properties;
    int64_t header_line = 0;
    bool fixed_size = true;       // no list properties
    size_t min_record_bytes = 0;  // sum of scalar sizes and list count sizes
  };
  // A vertex property the cloud exposes (x, y, z, red, green, blue).
  struct Channel {
    int property = -1;  // index in the vertex element
    cloud_io::ScalarType type = cloud_io::ScalarType::kFloat32;
    size_t offset = 0;  // within a record, when the vertex element is fixed-size
  };

  PlyFile() = default;
  Status ParseHeader();
  Status ParseBinaryBody(const CloudReadOptions& options);
  Status ParseAsciiBody(const CloudReadOptions& options);
  Status StartVertices(const Element& vertex, const CloudReadOptions& options,
                       std::string_view place);
  Result<std::string> SerializeBinary(const PointCloud& replacement) const;
  Result<std::string> SerializeAscii(const PointCloud& replacement) const;
  // Calls on_record(index, offsets) for each record of a variable-size element
  // starting at *pos, where offsets[k] is the offset in bytes_ of property k.
  template <typename OnRecord>
  Status WalkVariableRecords(const Element& element, size_t* pos, OnRecord&& on_record) const;
  // Checks the structure and every value of an ascii body; calls
  // on_vertices(element, place) on reaching the vertex element and
  // on_token(record, property, token, line, value) for each scalar vertex value.
  template <typename OnVertices, typename OnToken>
  Status WalkAsciiBody(OnVertices&& on_vertices, OnToken&& on_token) const;

  std::string bytes_;
  Encoding encoding_ = Encoding::kAscii;
  size_t body_offset_ = 0;
  int64_t header_lines_ = 0;
  std::vector<Element> elements_;
  int vertex_element_ = -1;
  Channel xyz_[3];
  Channel rgb_[3];
  bool has_colors_ = false;
  size_t vertex_offset_ = 0;  // binary: offset in bytes_ of the first vertex record
  PointCloud cloud_;
};

}  // namespace pointmark
