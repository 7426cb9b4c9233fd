#include "core/io/ply_file.h"

#include <cmath>
#include <utility>

#include "core/io/cloud_io_text.h"

namespace pointmark {

using cloud_io::ScalarType;

namespace {

std::string LinePlace(int64_t line) { return "line " + std::to_string(line) + ": "; }
std::string BytePlace(size_t offset) { return "byte offset " + std::to_string(offset) + ": "; }

const char* kAxisNames[3] = {"x", "y", "z"};

// Accepted spellings of the color channels, in order of preference.
constexpr std::string_view kColorNames[][3] = {
    {"red", "green", "blue"}, {"r", "g", "b"}, {"diffuse_red", "diffuse_green", "diffuse_blue"}};

std::string NonFiniteMessage(Eigen::Index vertex, int axis, double value) {
  return "vertex " + std::to_string(vertex) + " has a non-finite coordinate (" + kAxisNames[axis] +
         " = " + std::to_string(value) + ")";
}

std::string NonFiniteColorMessage(Eigen::Index vertex, std::string_view channel, double value) {
  return "vertex " + std::to_string(vertex) + " has a non-finite color (" + std::string(channel) +
         " = " + std::to_string(value) + ")";
}

}  // namespace

Result<PlyFile> PlyFile::Parse(std::string_view bytes, const CloudReadOptions& options) {
  PlyFile file;
  file.bytes_.assign(bytes);
  PM_RETURN_IF_ERROR(file.ParseHeader());
  if (file.encoding_ == Encoding::kAscii) {
    PM_RETURN_IF_ERROR(file.ParseAsciiBody(options));
  } else {
    PM_RETURN_IF_ERROR(file.ParseBinaryBody(options));
  }
  return file;
}

Status PlyFile::ParseHeader() {
  cloud_io::LineCursor lines(bytes_);
  std::string_view line;
  if (!lines.Next(&line) || line != "ply" || !lines.terminated()) {
    return InvalidArgument("line 1: not a PLY file (the first line must be 'ply')");
  }
  bool have_format = false;
  bool ended = false;
  while (!ended && lines.Next(&line)) {
    const int64_t n = lines.line_number();
    const std::vector<std::string_view> words = cloud_io::SplitWords(line);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      if (have_format) return InvalidArgument(LinePlace(n) + "second 'format' line");
      if (words.size() != 3) {
        return InvalidArgument(LinePlace(n) + "expected 'format <encoding> 1.0'");
      }
      if (words[1] == "ascii") {
        encoding_ = Encoding::kAscii;
      } else if (words[1] == "binary_little_endian") {
        encoding_ = Encoding::kBinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        encoding_ = Encoding::kBinaryBigEndian;
      } else {
        return InvalidArgument(LinePlace(n) + "unknown PLY encoding " + Quote(words[1]));
      }
      if (cloud_io::ParseDouble(words[2]) != 1.0) {
        return InvalidArgument(LinePlace(n) + "unsupported PLY version " + Quote(words[2]));
      }
      have_format = true;
    } else if (key == "element") {
      if (!have_format) return InvalidArgument(LinePlace(n) + "'element' before the 'format' line");
      std::optional<uint64_t> count;
      if (words.size() == 3) count = cloud_io::ParseUint64(words[2]);
      if (!count) return InvalidArgument(LinePlace(n) + "expected 'element <name> <count>'");
      for (const Element& e : elements_) {
        if (e.name == words[1]) {
          return InvalidArgument(LinePlace(n) + "second element named " + Quote(words[1]));
        }
      }
      Element e;
      e.name = std::string(words[1]);
      e.count = *count;
      e.header_line = n;
      elements_.push_back(std::move(e));
    } else if (key == "property") {
      if (elements_.empty())
        return InvalidArgument(LinePlace(n) + "'property' before any 'element'");
      Property p;
      if (words.size() == 5 && words[1] == "list") {
        std::optional<ScalarType> count_type = cloud_io::ParsePlyScalarType(words[2]);
        std::optional<ScalarType> item_type = cloud_io::ParsePlyScalarType(words[3]);
        if (!count_type) {
          return InvalidArgument(LinePlace(n) + "unknown PLY type " + Quote(words[2]));
        }
        if (!item_type) {
          return InvalidArgument(LinePlace(n) + "unknown PLY type " + Quote(words[3]));
        }
        if (!cloud_io::IsIntegerType(*count_type)) {
          return InvalidArgument(LinePlace(n) + "list count type " + Quote(words[2]) +
                                 " is not an integer type");
        }
        p.is_list = true;
        p.count_type = *count_type;
        p.type = *item_type;
        p.name = std::string(words[4]);
      } else if (words.size() == 3 && words[1] != "list") {
        std::optional<ScalarType> type = cloud_io::ParsePlyScalarType(words[1]);
        if (!type) return InvalidArgument(LinePlace(n) + "unknown PLY type " + Quote(words[1]));
        p.type = *type;
        p.name = std::string(words[2]);
      } else {
        return InvalidArgument(LinePlace(n) +
                               "expected 'property <type> <name>' or "
                               "'property list <count type> <item type> <name>'");
      }
      Element& e = elements_.back();
      for (const Property& q : e.properties) {
        if (q.name == p.name) {
          return InvalidArgument(LinePlace(n) + "second property " + Quote(p.name) +
                                 " in element " + Quote(e.name));
        }
      }
      e.properties.push_back(std::move(p));
    } else if (key == "end_header") {
      if (words.size() != 1) return InvalidArgument(LinePlace(n) + "text after 'end_header'");
      ended = true;
    } else {
      return InvalidArgument(LinePlace(n) + "unknown PLY header keyword " + Quote(key));
    }
  }
  if (!ended) {
    return InvalidArgument(LinePlace(lines.line_number()) + "the header has no 'end_header' line");
  }
  if (!have_format)
    return InvalidArgument(LinePlace(lines.line_number()) + "the header has no 'format' line");
  header_lines_ = lines.line_number();
  body_offset_ = lines.pos();

  for (size_t i = 0; i < elements_.size(); ++i) {
    Element& e = elements_[i];
    for (const Property& p : e.properties) {
      e.fixed_size = e.fixed_size && !p.is_list;
      e.min_record_bytes += cloud_io::ScalarSize(p.is_list ? p.count_type : p.type);
    }
    if (e.name == "vertex") vertex_element_ = static_cast<int>(i);
  }
  if (vertex_element_ < 0) {
    return InvalidArgument(LinePlace(header_lines_) + "the header declares no 'vertex' element");
  }
  const Element& vertex = elements_[vertex_element_];
  if (vertex.count == 0) {
    return InvalidArgument(LinePlace(vertex.header_line) +
                           "element 'vertex' has 0 vertices: the cloud is empty");
  }
  auto find = [&](std::string_view name) {
    for (size_t k = 0; k < vertex.properties.size(); ++k) {
      if (vertex.properties[k].name == name && !vertex.properties[k].is_list)
        return static_cast<int>(k);
    }
    return -1;
  };
  for (int j = 0; j < 3; ++j) {
    xyz_[j].property = find(kAxisNames[j]);
    if (xyz_[j].property < 0) {
      return InvalidArgument(LinePlace(vertex.header_line) +
                             "element 'vertex' has no scalar property '" + kAxisNames[j] + "'");
    }
  }
  for (const auto& names : kColorNames) {
    Channel c[3];
    for (int j = 0; j < 3; ++j) c[j].property = find(names[j]);
    if (c[0].property >= 0 && c[1].property >= 0 && c[2].property >= 0) {
      for (int j = 0; j < 3; ++j) rgb_[j] = c[j];
      has_colors_ = true;
      break;
    }
  }
  // Types, and offsets within a fixed-size record.
  std::vector<size_t> offsets(vertex.properties.size());
  size_t offset = 0;
  for (size_t k = 0; k < vertex.properties.size(); ++k) {
    offsets[k] = offset;
    offset += cloud_io::ScalarSize(vertex.properties[k].type);
  }
  for (Channel* c : {&xyz_[0], &xyz_[1], &xyz_[2], &rgb_[0], &rgb_[1], &rgb_[2]}) {
    if (c->property < 0) continue;
    c->type = vertex.properties[c->property].type;
    c->offset = offsets[c->property];
  }
  return Status::Ok();
}

Status PlyFile::StartVertices(const Element& vertex, const CloudReadOptions& options,
                              std::string_view place) {
  if (options.max_point_bytes >= 0 &&
      vertex.min_record_bytes > static_cast<uint64_t>(options.max_point_bytes)) {
    return ResourceExhausted(LinePlace(vertex.header_line) + "a vertex takes at least " +
                             std::to_string(vertex.min_record_bytes) +
                             " bytes, more than the limit of " +
                             std::to_string(options.max_point_bytes) + " bytes per point");
  }
  if (options.max_points >= 0 && vertex.count > static_cast<uint64_t>(options.max_points)) {
    return ResourceExhausted(std::string(place) + "element 'vertex' has " +
                             std::to_string(vertex.count) + " vertices, more than the limit of " +
                             std::to_string(options.max_points));
  }
  const auto n = static_cast<Eigen::Index>(vertex.count);
  cloud_.positions.resize(n, 3);
  if (has_colors_) cloud_.colors.resize(n, 3);
  return Status::Ok();
}

template <typename OnRecord>
Status PlyFile::WalkVariableRecords(const Element& element, size_t* pos,
                                    OnRecord&& on_record) const {
  const bool swap = cloud_io::NeedsSwap(encoding_ == Encoding::kBinaryBigEndian);
  const size_t size = bytes_.size();
  std::vector<size_t> offsets(element.properties.size());
  for (uint64_t r = 0; r < element.count; ++r) {
    for (size_t k = 0; k < element.properties.size(); ++k) {
      const Property& p = element.properties[k];
      offsets[k] = *pos;
      const size_t remaining = size - *pos;
      const size_t head = cloud_io::ScalarSize(p.is_list ? p.count_type : p.type);
      if (head > remaining) {
        return InvalidArgument(BytePlace(*pos) + "data ends inside " + element.name + " " +
                               std::to_string(r) + " (property '" + p.name + "' needs " +
                               std::to_string(head) + " bytes, " + std::to_string(remaining) +
                               " remain)");
      }
      *pos += head;
      if (!p.is_list) continue;
      const double items = cloud_io::LoadScalar(bytes_.data() + offsets[k], p.count_type, swap);
      if (items < 0) {
        return InvalidArgument(BytePlace(offsets[k]) + element.name + " " + std::to_string(r) +
                               ": negative list count " +
                               std::to_string(static_cast<int64_t>(items)) + " in '" + p.name +
                               "'");
      }
      const size_t item_size = cloud_io::ScalarSize(p.type);
      const auto n = static_cast<uint64_t>(items);
      if (n > (size - *pos) / item_size) {
        return InvalidArgument(BytePlace(offsets[k]) + element.name + " " + std::to_string(r) +
                               ": list '" + p.name + "' declares " + std::to_string(n) +
                               " items of " + std::to_string(item_size) + " bytes, but only " +
                               std::to_string(size - *pos) + " bytes remain");
      }
      *pos += n * item_size;
    }
    PM_RETURN_IF_ERROR(on_record(r, offsets));
  }
  return Status::Ok();
}

Status PlyFile::ParseBinaryBody(const CloudReadOptions& options) {
  const bool swap = cloud_io::NeedsSwap(encoding_ == Encoding::kBinaryBigEndian);
  size_t pos = body_offset_;
  for (size_t i = 0; i < elements_.size(); ++i) {
    const Element& e = elements_[i];
    if (e.properties.empty() || e.count == 0) continue;
    const size_t remaining = bytes_.size() - pos;
    if (e.count > remaining / e.min_record_bytes) {
      return InvalidArgument(BytePlace(pos) + "element '" + e.name + "' declares " +
                             std::to_string(e.count) + " records of at least " +
                             std::to_string(e.min_record_bytes) + " bytes, but only " +
                             std::to_string(remaining) + " bytes remain");
    }
    const bool is_vertex = static_cast<int>(i) == vertex_element_;
    if (is_vertex) {
      PM_RETURN_IF_ERROR(StartVertices(e, options, BytePlace(pos)));
      vertex_offset_ = pos;
    }
    if (e.fixed_size) {
      if (is_vertex) {
        const Eigen::Index n = cloud_.size();
        for (int j = 0; j < 3; ++j) {
          cloud_io::LoadStridedColumn(xyz_[j].type, swap, bytes_.data() + pos + xyz_[j].offset,
                                      e.min_record_bytes, static_cast<size_t>(n),
                                      cloud_.positions.col(j).data());
        }
        if (has_colors_) {
          for (int j = 0; j < 3; ++j) {
            cloud_io::LoadStridedColumn(rgb_[j].type, swap, bytes_.data() + pos + rgb_[j].offset,
                                        e.min_record_bytes, static_cast<size_t>(n),
                                        cloud_.colors.col(j).data());
          }
        }
        for (Eigen::Index v = 0; v < n; ++v) {
          const size_t record = pos + static_cast<size_t>(v) * e.min_record_bytes;
          for (int j = 0; j < 3; ++j) {
            if (!std::isfinite(cloud_.positions(v, j))) {
              return InvalidArgument(BytePlace(record + xyz_[j].offset) +
                                     NonFiniteMessage(v, j, cloud_.positions(v, j)));
            }
            if (has_colors_ && !std::isfinite(cloud_.colors(v, j))) {
              return InvalidArgument(BytePlace(record + rgb_[j].offset) +
                                     NonFiniteColorMessage(v, e.properties[rgb_[j].property].name,
                                                           cloud_.colors(v, j)));
            }
          }
        }
      }
      pos += e.count * e.min_record_bytes;
    } else if (is_vertex) {
      PM_RETURN_IF_ERROR(
          WalkVariableRecords(e, &pos, [&](uint64_t r, const std::vector<size_t>& offsets) {
            const auto v = static_cast<Eigen::Index>(r);
            for (int j = 0; j < 3; ++j) {
              const size_t at = offsets[xyz_[j].property];
              const double value = cloud_io::LoadScalar(bytes_.data() + at, xyz_[j].type, swap);
              if (!std::isfinite(value))
                return InvalidArgument(BytePlace(at) + NonFiniteMessage(v, j, value));
              cloud_.positions(v, j) = value;
            }
            if (has_colors_) {
              for (int j = 0; j < 3; ++j) {
                const size_t at = offsets[rgb_[j].property];
                const double value = cloud_io::LoadScalar(bytes_.data() + at, rgb_[j].type, swap);
                if (!std::isfinite(value)) {
                  return InvalidArgument(
                      BytePlace(at) +
                      NonFiniteColorMessage(v, e.properties[rgb_[j].property].name, value));
                }
                cloud_.colors(v, j) = value;
              }
            }
            return Status::Ok();
          }));
    } else {
      PM_RETURN_IF_ERROR(WalkVariableRecords(
          e, &pos, [](uint64_t, const std::vector<size_t>&) { return Status::Ok(); }));
    }
  }
  // Bytes after the last element (some writers pad) are kept as they are.
  return Status::Ok();
}

template <typename OnVertices, typename OnToken>
Status PlyFile::WalkAsciiBody(OnVertices&& on_vertices, OnToken&& on_token) const {
  cloud_io::TokenCursor cursor(bytes_, body_offset_, header_lines_ + 1);
  std::string_view token;
  for (size_t i = 0; i < elements_.size(); ++i) {
    const Element& e = elements_[i];
    if (e.properties.empty() || e.count == 0) continue;
    // Every value takes at least one character and one separator.
    const size_t remaining = bytes_.size() - cursor.pos();
    if (e.count > (remaining + 1) / (2 * e.properties.size())) {
      return InvalidArgument(LinePlace(cursor.line()) + "element '" + e.name + "' declares " +
                             std::to_string(e.count) + " records of " +
                             std::to_string(e.properties.size()) + " values, but only " +
                             std::to_string(remaining) + " bytes remain");
    }
    const bool is_vertex = static_cast<int>(i) == vertex_element_;
    if (is_vertex) PM_RETURN_IF_ERROR(on_vertices(e, LinePlace(cursor.line())));
    for (uint64_t r = 0; r < e.count; ++r) {
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const Property& p = e.properties[k];
        auto next = [&](ScalarType type) -> Result<double> {
          if (!cursor.Next(&token)) {
            return InvalidArgument(LinePlace(cursor.line()) + "data ends inside " + e.name + " " +
                                   std::to_string(r) + " (property '" + p.name + "')");
          }
          std::optional<double> value = cloud_io::ParseScalarText(token, type);
          if (!value) {
            return InvalidArgument(LinePlace(cursor.line()) + Quote(token) + " is not a " +
                                   std::string(cloud_io::ScalarTypeName(type)) + " (" + e.name +
                                   " " + std::to_string(r) + ", property '" + p.name + "')");
          }
          return *value;
        };
        if (!p.is_list) {
          PM_ASSIGN_OR_RETURN(const double value, next(p.type));
          if (is_vertex)
            PM_RETURN_IF_ERROR(on_token(r, static_cast<int>(k), token, cursor.line(), value));
          continue;
        }
        PM_ASSIGN_OR_RETURN(const double items, next(p.count_type));
        const int64_t count_line = cursor.line();
        if (items < 0) {
          return InvalidArgument(LinePlace(count_line) + e.name + " " + std::to_string(r) +
                                 ": negative list count " + Quote(token) + " in '" + p.name + "'");
        }
        const size_t left = bytes_.size() - cursor.pos();
        if (items > static_cast<double>(left / 2 + 1)) {
          return InvalidArgument(LinePlace(count_line) + e.name + " " + std::to_string(r) +
                                 ": list '" + p.name + "' declares " + Quote(token) +
                                 " items, but only " + std::to_string(left) + " bytes remain");
        }
        for (auto m = static_cast<uint64_t>(items); m > 0; --m) {
          PM_ASSIGN_OR_RETURN(const double item, next(p.type));
          (void)item;
        }
      }
    }
  }
  if (cursor.Next(&token)) {
    return InvalidArgument(LinePlace(cursor.line()) + "unexpected " + Quote(token) +
                           " after the last element");
  }
  return Status::Ok();
}

Status PlyFile::ParseAsciiBody(const CloudReadOptions& options) {
  // Which cloud value, if any, each vertex property feeds: 0-2 x y z, 3-5 r g b.
  std::vector<int> role(elements_[vertex_element_].properties.size(), -1);
  for (int j = 0; j < 3; ++j) role[xyz_[j].property] = j;
  if (has_colors_) {
    for (int j = 0; j < 3; ++j) role[rgb_[j].property] = 3 + j;
  }
  return WalkAsciiBody(
      [&](const Element& vertex, const std::string& place) {
        return StartVertices(vertex, options, place);
      },
      [&](uint64_t r, int k, std::string_view, int64_t line, double value) {
        const int j = role[k];
        const auto v = static_cast<Eigen::Index>(r);
        if (j < 0) return Status::Ok();
        if (j >= 3) {
          if (!std::isfinite(value)) {
            return InvalidArgument(
                LinePlace(line) +
                NonFiniteColorMessage(
                    v, elements_[vertex_element_].properties[rgb_[j - 3].property].name, value));
          }
          cloud_.colors(v, j - 3) = value;
          return Status::Ok();
        }
        if (!std::isfinite(value))
          return InvalidArgument(LinePlace(line) + NonFiniteMessage(v, j, value));
        cloud_.positions(v, j) = value;
        return Status::Ok();
      });
}

Result<std::string> PlyFile::Serialize(const PointCloud& replacement) const {
  return encoding_ == Encoding::kAscii ? SerializeAscii(replacement) : SerializeBinary(replacement);
}

Result<std::string> PlyFile::SerializeBinary(const PointCloud& replacement) const {
  const bool swap = cloud_io::NeedsSwap(encoding_ == Encoding::kBinaryBigEndian);
  const bool colors = has_colors_ && replacement.has_colors();
  std::string out = bytes_;
  // Writes vertex v's values given the offset of each channel's bytes.
  auto write = [&](Eigen::Index v, auto offset_of) -> Status {
    for (int j = 0; j < 3; ++j) {
      const double value = replacement.positions(v, j);
      std::optional<double> fitted = cloud_io::FitCoordinate(value, xyz_[j].type);
      if (!fitted) return cloud_io::CoordinateDoesNotFit(v, j, value, xyz_[j].type);
      cloud_io::StoreScalar(out.data() + offset_of(xyz_[j]), xyz_[j].type, swap, *fitted);
    }
    if (colors) {
      for (int j = 0; j < 3; ++j) {
        cloud_io::StoreScalar(out.data() + offset_of(rgb_[j]), rgb_[j].type, swap,
                              cloud_io::FitChannel(replacement.colors(v, j), rgb_[j].type));
      }
    }
    return Status::Ok();
  };
  const Element& vertex = elements_[vertex_element_];
  if (vertex.fixed_size) {
    for (Eigen::Index v = 0; v < cloud_.size(); ++v) {
      const size_t base = vertex_offset_ + static_cast<size_t>(v) * vertex.min_record_bytes;
      PM_RETURN_IF_ERROR(write(v, [&](const Channel& c) { return base + c.offset; }));
    }
  } else {
    size_t pos = vertex_offset_;
    PM_RETURN_IF_ERROR(
        WalkVariableRecords(vertex, &pos, [&](uint64_t r, const std::vector<size_t>& offsets) {
          return write(static_cast<Eigen::Index>(r),
                       [&](const Channel& c) { return offsets[c.property]; });
        }));
  }
  return out;
}

Result<std::string> PlyFile::SerializeAscii(const PointCloud& replacement) const {
  const bool colors = has_colors_ && replacement.has_colors();
  std::vector<int> role(elements_[vertex_element_].properties.size(), -1);
  for (int j = 0; j < 3; ++j) role[xyz_[j].property] = j;
  if (colors) {
    for (int j = 0; j < 3; ++j) role[rgb_[j].property] = 3 + j;
  }
  std::string out;
  out.reserve(bytes_.size() + bytes_.size() / 8);
  size_t copied = 0;
  Status status = WalkAsciiBody(
      [](const Element&, const std::string&) { return Status::Ok(); },
      [&](uint64_t r, int k, std::string_view token, int64_t, double old_value) {
        const int j = role[k];
        if (j < 0) return Status::Ok();
        const auto v = static_cast<Eigen::Index>(r);
        double value;
        ScalarType type;
        if (j < 3) {
          type = xyz_[j].type;
          std::optional<double> fitted = cloud_io::FitCoordinate(replacement.positions(v, j), type);
          if (!fitted)
            return cloud_io::CoordinateDoesNotFit(v, j, replacement.positions(v, j), type);
          value = *fitted;
        } else {
          type = rgb_[j - 3].type;
          value = cloud_io::FitChannel(replacement.colors(v, j - 3), type);
        }
        // Unchanged values keep their original text.
        if (value == old_value && std::signbit(value) == std::signbit(old_value))
          return Status::Ok();
        const size_t begin = static_cast<size_t>(token.data() - bytes_.data());
        out.append(bytes_, copied, begin - copied);
        cloud_io::AppendScalarText(&out, value, type);
        copied = begin + token.size();
        return Status::Ok();
      });
  PM_RETURN_IF_ERROR(status);
  out.append(bytes_, copied, std::string::npos);
  return out;
}

std::string PlyFile::Describe() const {
  static constexpr const char* kEncodingNames[] = {"ascii", "binary_little_endian",
                                                   "binary_big_endian"};
  const Element& vertex = elements_[vertex_element_];
  std::string s = "ply ";
  s += kEncodingNames[static_cast<int>(encoding_)];
  s += ", " + std::to_string(vertex.count) + " vertices (";
  for (size_t k = 0; k < vertex.properties.size(); ++k) {
    if (k > 0) s += ' ';
    s += vertex.properties[k].name;
  }
  s += ")";
  const size_t others = elements_.size() - 1;
  if (others > 0)
    s += ", " + std::to_string(others) + (others == 1 ? " other element" : " other elements");
  return s;
}

Result<std::string> PlyFile::SerializeNew(const PointCloud& cloud) {
  const bool colors = cloud.has_colors();
  const Eigen::Index n = cloud.size();
  std::string out =
      "ply\nformat binary_little_endian 1.0\ncomment written by pointmark\nelement vertex " +
      std::to_string(n) + "\nproperty float x\nproperty float y\nproperty float z\n";
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "end_header\n";
  const size_t stride = 12 + (colors ? 3 : 0);
  const size_t header = out.size();
  out.resize(header + static_cast<size_t>(n) * stride);
  const bool swap = cloud_io::NeedsSwap(false);
  for (Eigen::Index v = 0; v < n; ++v) {
    char* p = out.data() + header + static_cast<size_t>(v) * stride;
    for (int j = 0; j < 3; ++j) {
      std::optional<double> fitted =
          cloud_io::FitCoordinate(cloud.positions(v, j), ScalarType::kFloat32);
      if (!fitted)
        return cloud_io::CoordinateDoesNotFit(v, j, cloud.positions(v, j), ScalarType::kFloat32);
      cloud_io::StoreAs<float>(p + 4 * j, static_cast<float>(*fitted), swap);
    }
    if (colors) {
      for (int j = 0; j < 3; ++j) {
        p[12 + j] = static_cast<char>(
            static_cast<uint8_t>(cloud_io::FitChannel(cloud.colors(v, j), ScalarType::kUint8)));
      }
    }
  }
  return out;
}

}  // namespace pointmark
