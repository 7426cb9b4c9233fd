#include "core/io/pcd_file.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <utility>

#include "core/io/cloud_io_text.h"
#include "core/io/lzf.h"

namespace pointmark {

using cloud_io::ScalarType;

namespace {

std::string LinePlace(int64_t line) { return "line " + std::to_string(line) + ": "; }
std::string BytePlace(size_t offset) { return "byte offset " + std::to_string(offset) + ": "; }

const char* kAxisNames[3] = {"x", "y", "z"};
constexpr const char* kDataNames[] = {"ascii", "binary", "binary_compressed"};
// A field's COUNT above this is treated as a corrupt header rather than data.
constexpr uint64_t kMaxFieldCount = 1 << 20;

// PCD binary data is little-endian.
constexpr bool kSwap = cloud_io::NeedsSwap(false);

std::string NonFiniteMessage(Eigen::Index point, int axis, double value) {
  return "point " + std::to_string(point) + " has a non-finite coordinate (" + kAxisNames[axis] +
         " = " + std::to_string(value) + ")";
}

uint32_t PackRgb(uint32_t old_bits, const Eigen::MatrixX3d& colors, Eigen::Index point) {
  uint32_t bits = old_bits & 0xFF000000u;
  for (int j = 0; j < 3; ++j) {
    const auto c =
        static_cast<uint32_t>(cloud_io::FitChannel(colors(point, j), ScalarType::kUint8));
    bits |= c << (16 - 8 * j);
  }
  return bits;
}

void UnpackRgb(uint32_t bits, Eigen::MatrixX3d* colors, Eigen::Index point) {
  for (int j = 0; j < 3; ++j)
    (*colors)(point, j) = static_cast<double>((bits >> (16 - 8 * j)) & 0xFFu);
}

// The packed bits that an ascii rgb value of `type` stands for: a float's bit
// pattern, or an integer's value.
uint32_t RgbBitsFromText(double value, ScalarType type) {
  if (type == ScalarType::kFloat32) return std::bit_cast<uint32_t>(static_cast<float>(value));
  return static_cast<uint32_t>(static_cast<int64_t>(value));
}

void AppendRgbText(std::string* out, uint32_t bits, ScalarType type) {
  switch (type) {
    case ScalarType::kFloat32:
      cloud_io::AppendScalarText(out, static_cast<double>(std::bit_cast<float>(bits)), type);
      break;
    case ScalarType::kInt32:
      cloud_io::AppendScalarText(out, static_cast<double>(std::bit_cast<int32_t>(bits)), type);
      break;
    default:
      cloud_io::AppendScalarText(out, static_cast<double>(bits), type);
      break;
  }
}

}  // namespace

Result<PcdFile> PcdFile::Parse(std::string_view bytes, const CloudReadOptions& options) {
  PcdFile file;
  file.bytes_.assign(bytes);
  PM_RETURN_IF_ERROR(file.ParseHeader());
  switch (file.data_) {
    case Data::kAscii:
      PM_RETURN_IF_ERROR(file.ParseAscii(options));
      break;
    case Data::kBinary:
      PM_RETURN_IF_ERROR(file.ParseBinary(options));
      break;
    case Data::kBinaryCompressed:
      PM_RETURN_IF_ERROR(file.ParseCompressed(options));
      break;
  }
  return file;
}

Status PcdFile::ParseHeader() {
  cloud_io::LineCursor lines(bytes_);
  std::string_view line;
  std::vector<std::string_view> names, sizes, types, counts;
  int64_t fields_line = 0, sizes_line = 0, types_line = 0, counts_line = 0, width_line = 0;
  std::optional<uint64_t> width, height, points;
  std::vector<std::string> seen;
  bool have_data = false;
  while (!have_data && lines.Next(&line)) {
    const int64_t n = lines.line_number();
    const std::vector<std::string_view> words = cloud_io::SplitWords(line);
    if (words.empty() || words[0][0] == '#') continue;
    const std::string_view key = words[0];
    const std::vector<std::string_view> args(words.begin() + 1, words.end());
    for (const std::string& s : seen) {
      if (s == key) return InvalidArgument(LinePlace(n) + "second " + std::string(key) + " line");
    }
    seen.emplace_back(key);
    auto one_number = [&](std::optional<uint64_t>* out) -> Status {
      if (args.size() == 1) *out = cloud_io::ParseUint64(args[0]);
      if (!*out)
        return InvalidArgument(LinePlace(n) + std::string(key) + " needs one non-negative integer");
      return Status::Ok();
    };
    if (key == "VERSION") {
      if (args.size() != 1 || (args[0] != "0.7" && args[0] != ".7")) {
        return InvalidArgument(LinePlace(n) + "unsupported PCD VERSION (only 0.7 is read)");
      }
    } else if (key == "FIELDS") {
      names = args;
      fields_line = n;
      fields_line_ = n;
    } else if (key == "SIZE") {
      sizes = args;
      sizes_line = n;
    } else if (key == "TYPE") {
      types = args;
      types_line = n;
    } else if (key == "COUNT") {
      counts = args;
      counts_line = n;
    } else if (key == "WIDTH") {
      PM_RETURN_IF_ERROR(one_number(&width));
      width_line = n;
    } else if (key == "HEIGHT") {
      PM_RETURN_IF_ERROR(one_number(&height));
    } else if (key == "POINTS") {
      PM_RETURN_IF_ERROR(one_number(&points));
      points_line_ = n;
    } else if (key == "VIEWPOINT") {
      bool ok = args.size() == 7;
      for (std::string_view a : args) ok = ok && cloud_io::ParseDouble(a).has_value();
      if (!ok)
        return InvalidArgument(LinePlace(n) + "VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)");
    } else if (key == "DATA") {
      if (args.size() == 1 && args[0] == "ascii") {
        data_ = Data::kAscii;
      } else if (args.size() == 1 && args[0] == "binary") {
        data_ = Data::kBinary;
      } else if (args.size() == 1 && args[0] == "binary_compressed") {
        data_ = Data::kBinaryCompressed;
      } else {
        return InvalidArgument(LinePlace(n) + "DATA must be ascii, binary or binary_compressed");
      }
      have_data = true;
    } else {
      return InvalidArgument(LinePlace(n) + "unknown PCD header keyword " + Quote(key));
    }
  }
  const int64_t last = lines.line_number();
  if (!have_data) return InvalidArgument(LinePlace(last) + "the PCD header has no DATA line");
  header_lines_ = last;
  data_offset_ = lines.pos();

  if (names.empty()) return InvalidArgument(LinePlace(last) + "the PCD header has no FIELDS line");
  if (sizes.empty()) return InvalidArgument(LinePlace(last) + "the PCD header has no SIZE line");
  if (types.empty()) return InvalidArgument(LinePlace(last) + "the PCD header has no TYPE line");
  if (!width) return InvalidArgument(LinePlace(last) + "the PCD header has no WIDTH line");
  auto same_length = [&](const std::vector<std::string_view>& v, int64_t at,
                         const char* what) -> Status {
    if (v.size() == names.size()) return Status::Ok();
    return InvalidArgument(LinePlace(at) + what + " has " + std::to_string(v.size()) +
                           " entries but FIELDS has " + std::to_string(names.size()));
  };
  PM_RETURN_IF_ERROR(same_length(sizes, sizes_line, "SIZE"));
  PM_RETURN_IF_ERROR(same_length(types, types_line, "TYPE"));
  if (!counts.empty()) PM_RETURN_IF_ERROR(same_length(counts, counts_line, "COUNT"));

  for (size_t f = 0; f < names.size(); ++f) {
    Field field;
    field.name = std::string(names[f]);
    std::optional<uint64_t> size = cloud_io::ParseUint64(sizes[f]);
    std::optional<ScalarType> type;
    if (size && types[f].size() == 1 && *size <= 8) {
      type = cloud_io::PcdScalarType(types[f][0], static_cast<int>(*size));
    }
    if (!type) {
      return InvalidArgument(LinePlace(types_line) + "unsupported TYPE " + Quote(types[f]) +
                             " with SIZE " + Quote(sizes[f]) + " for field " + Quote(names[f]));
    }
    field.type = *type;
    field.size = cloud_io::ScalarSize(*type);
    if (!counts.empty()) {
      std::optional<uint64_t> count = cloud_io::ParseUint64(counts[f]);
      if (!count || *count == 0 || *count > kMaxFieldCount) {
        return InvalidArgument(LinePlace(counts_line) + "COUNT " + Quote(counts[f]) + " of field " +
                               Quote(names[f]) + " must be 1 to " + std::to_string(kMaxFieldCount));
      }
      field.count = static_cast<int>(*count);
    }
    field.offset = stride_;
    stride_ += static_cast<size_t>(field.size) * field.count;
    values_per_point_ += field.count;
    for (const Field& other : fields_) {
      if (other.name == field.name && field.name != "_") {
        return InvalidArgument(LinePlace(fields_line) + "second field named " + Quote(field.name));
      }
    }
    fields_.push_back(std::move(field));
  }

  width_ = *width;
  height_ = height.value_or(1);
  uint64_t product = 0;
  const bool overflow = __builtin_mul_overflow(width_, height_, &product);
  if (points) {
    if (overflow || product != *points) {
      return InvalidArgument(LinePlace(points_line_) + "POINTS " + std::to_string(*points) +
                             " differs from WIDTH * HEIGHT = " + std::to_string(width_) + " * " +
                             std::to_string(height_));
    }
    points_ = *points;
  } else {
    if (overflow) return InvalidArgument(LinePlace(width_line) + "WIDTH * HEIGHT overflows");
    points_ = product;
    points_line_ = width_line;
  }

  for (int j = 0; j < 3; ++j) {
    for (size_t f = 0; f < fields_.size(); ++f) {
      if (fields_[f].name == kAxisNames[j]) xyz_[j] = static_cast<int>(f);
    }
    if (xyz_[j] < 0) {
      return InvalidArgument(LinePlace(fields_line) + "no field '" + kAxisNames[j] + "' in FIELDS");
    }
    if (fields_[xyz_[j]].count != 1) {
      return InvalidArgument(LinePlace(counts_line) + "field '" + kAxisNames[j] + "' has COUNT " +
                             std::to_string(fields_[xyz_[j]].count) + ", needs 1");
    }
  }
  for (size_t f = 0; f < fields_.size(); ++f) {
    const Field& field = fields_[f];
    if ((field.name == "rgb" || field.name == "rgba") && field.size == 4 && field.count == 1) {
      rgb_ = static_cast<int>(f);
      break;
    }
  }
  return Status::Ok();
}

Status PcdFile::CheckPointCount(size_t data_bytes, const CloudReadOptions& options) const {
  if (points_ == 0)
    return InvalidArgument(LinePlace(points_line_) + "the file has 0 points: the cloud is empty");
  if (options.max_point_bytes >= 0 && stride_ > static_cast<uint64_t>(options.max_point_bytes)) {
    return ResourceExhausted(LinePlace(fields_line_) + "a point takes " + std::to_string(stride_) +
                             " bytes, more than the limit of " +
                             std::to_string(options.max_point_bytes) + " bytes per point");
  }
  // Each point takes stride_ bytes in binary; in ascii at least one character
  // and one separator per value.
  const size_t min_point_bytes = data_ == Data::kAscii ? 2 * values_per_point_ : stride_;
  const size_t slack = data_ == Data::kAscii ? 1 : 0;
  if (points_ > (data_bytes + slack) / min_point_bytes) {
    const std::string place =
        data_ == Data::kAscii ? LinePlace(header_lines_ + 1) : BytePlace(data_offset_);
    return InvalidArgument(place + std::to_string(points_) + " points of at least " +
                           std::to_string(min_point_bytes) + " bytes do not fit the " +
                           std::to_string(data_bytes) + " bytes of data");
  }
  if (options.max_points >= 0 && points_ > static_cast<uint64_t>(options.max_points)) {
    return ResourceExhausted(LinePlace(points_line_) + "the file has " + std::to_string(points_) +
                             " points, more than the limit of " +
                             std::to_string(options.max_points));
  }
  return Status::Ok();
}

size_t PcdFile::FieldBase(int field) const {
  const Field& f = fields_[field];
  return data_ == Data::kBinaryCompressed ? static_cast<size_t>(points_) * f.offset : f.offset;
}

size_t PcdFile::FieldStep(int field) const {
  const Field& f = fields_[field];
  return data_ == Data::kBinaryCompressed ? static_cast<size_t>(f.size) * f.count : stride_;
}

template <typename Place>
Status PcdFile::LoadBinaryValues(const char* data, Place&& place) {
  const auto n = static_cast<Eigen::Index>(points_);
  cloud_.positions.resize(n, 3);
  for (int j = 0; j < 3; ++j) {
    const Field& f = fields_[xyz_[j]];
    const size_t base = FieldBase(xyz_[j]);
    const size_t step = FieldStep(xyz_[j]);
    cloud_io::LoadStridedColumn(f.type, kSwap, data + base, step, points_,
                                cloud_.positions.col(j).data());
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!std::isfinite(cloud_.positions(i, j))) {
        return InvalidArgument(place(base + static_cast<size_t>(i) * step) +
                               NonFiniteMessage(i, j, cloud_.positions(i, j)));
      }
      if (!cloud_io::CoordinateIsExact(cloud_.positions(i, j), f.type)) {
        return InvalidArgument(
            place(base + static_cast<size_t>(i) * step) +
            cloud_io::InexactCoordinateMessage(i, j, cloud_.positions(i, j), f.type));
      }
    }
  }
  if (rgb_ >= 0) {
    cloud_.colors.resize(n, 3);
    const char* first = data + FieldBase(rgb_);
    const size_t step = FieldStep(rgb_);
    for (Eigen::Index i = 0; i < n; ++i) {
      UnpackRgb(cloud_io::LoadAs<uint32_t>(first + static_cast<size_t>(i) * step, kSwap),
                &cloud_.colors, i);
    }
  }
  return Status::Ok();
}

Status PcdFile::ParseBinary(const CloudReadOptions& options) {
  PM_RETURN_IF_ERROR(CheckPointCount(bytes_.size() - data_offset_, options));
  return LoadBinaryValues(bytes_.data() + data_offset_,
                          [&](size_t offset) { return BytePlace(data_offset_ + offset); });
}

Status PcdFile::ParseCompressed(const CloudReadOptions& options) {
  const size_t at = data_offset_;
  if (bytes_.size() - at < 8) {
    return InvalidArgument(BytePlace(at) + "binary_compressed data needs 8 bytes of sizes, " +
                           std::to_string(bytes_.size() - at) + " remain");
  }
  const uint32_t compressed = cloud_io::LoadAs<uint32_t>(bytes_.data() + at, kSwap);
  const uint32_t uncompressed = cloud_io::LoadAs<uint32_t>(bytes_.data() + at + 4, kSwap);
  if (points_ == 0) return CheckPointCount(0, options);
  if (uncompressed / kLzfMaxExpansion > compressed) {
    return InvalidArgument(BytePlace(at + 4) + std::to_string(compressed) +
                           " compressed bytes cannot decode to " + std::to_string(uncompressed) +
                           " bytes");
  }
  if (points_ > uncompressed / stride_ || points_ * stride_ != uncompressed) {
    return InvalidArgument(BytePlace(at + 4) + "uncompressed size " + std::to_string(uncompressed) +
                           " differs from POINTS * point size = " + std::to_string(points_) +
                           " * " + std::to_string(stride_));
  }
  if (compressed > bytes_.size() - at - 8) {
    return InvalidArgument(BytePlace(at) + "compressed size " + std::to_string(compressed) +
                           " exceeds the " + std::to_string(bytes_.size() - at - 8) +
                           " bytes that remain");
  }
  PM_RETURN_IF_ERROR(CheckPointCount(uncompressed, options));
  if (options.max_expansion >= 0 &&
      uncompressed / static_cast<uint64_t>(options.max_expansion) > bytes_.size()) {
    return ResourceExhausted(BytePlace(at + 4) + "binary_compressed data would expand to " +
                             std::to_string(uncompressed) + " bytes, more than " +
                             std::to_string(options.max_expansion) + " times the file's " +
                             std::to_string(bytes_.size()) + " bytes");
  }
  Result<std::string> columns =
      LzfDecompress(std::string_view(bytes_).substr(at + 8, compressed), uncompressed);
  if (!columns.ok())
    return columns.status().WithContext(BytePlace(at + 8) + "binary_compressed data");
  columns_ = std::move(columns).value();
  trailing_ = at + 8 + compressed;
  return LoadBinaryValues(columns_.data(), [](size_t offset) {
    return "byte offset " + std::to_string(offset) + " of the decompressed data: ";
  });
}

template <typename OnLine>
Status PcdFile::WalkAsciiLines(OnLine&& on_line) const {
  cloud_io::LineCursor lines(bytes_, data_offset_);
  std::string_view line;
  uint64_t point = 0;
  while (lines.Next(&line)) {
    const int64_t n = header_lines_ + lines.line_number();
    const std::vector<std::string_view> words = cloud_io::SplitWords(line);
    if (words.empty()) continue;
    if (point == points_) {
      return InvalidArgument(LinePlace(n) +
                             "more point lines than POINTS = " + std::to_string(points_));
    }
    if (words.size() != values_per_point_) {
      return InvalidArgument(LinePlace(n) + "expected " + std::to_string(values_per_point_) +
                             " values, found " + std::to_string(words.size()));
    }
    PM_RETURN_IF_ERROR(on_line(static_cast<Eigen::Index>(point), words, n));
    ++point;
  }
  if (point < points_) {
    return InvalidArgument(LinePlace(header_lines_ + lines.line_number()) + "data ends after " +
                           std::to_string(point) + " of " + std::to_string(points_) + " points");
  }
  return Status::Ok();
}

Status PcdFile::ParseAscii(const CloudReadOptions& options) {
  PM_RETURN_IF_ERROR(CheckPointCount(bytes_.size() - data_offset_, options));
  const auto n = static_cast<Eigen::Index>(points_);
  cloud_.positions.resize(n, 3);
  if (rgb_ >= 0) cloud_.colors.resize(n, 3);
  std::vector<int> token_field;
  for (size_t f = 0; f < fields_.size(); ++f)
    token_field.insert(token_field.end(), fields_[f].count, static_cast<int>(f));
  return WalkAsciiLines(
      [&](Eigen::Index point, const std::vector<std::string_view>& words, int64_t line) {
        for (size_t t = 0; t < words.size(); ++t) {
          const int f = token_field[t];
          const ScalarType type = fields_[f].type;
          std::optional<double> value = cloud_io::ParseScalarText(words[t], type);
          if (!value) {
            return InvalidArgument(LinePlace(line) + Quote(words[t]) + " is not a " +
                                   std::string(cloud_io::ScalarTypeName(type)) + " (field " +
                                   Quote(fields_[f].name) + ")");
          }
          if (f == rgb_) UnpackRgb(RgbBitsFromText(*value, type), &cloud_.colors, point);
          for (int j = 0; j < 3; ++j) {
            if (f != xyz_[j]) continue;
            if (!std::isfinite(*value))
              return InvalidArgument(LinePlace(line) + NonFiniteMessage(point, j, *value));
            if (!cloud_io::CoordinateIsExact(*value, type)) {
              return InvalidArgument(LinePlace(line) +
                                     cloud_io::InexactCoordinateMessage(point, j, *value, type));
            }
            cloud_.positions(point, j) = *value;
          }
        }
        return Status::Ok();
      });
}

Status PcdFile::StoreBinaryValues(const PointCloud& replacement, char* data, bool* changed) const {
  auto store = [&](char* at, ScalarType type, double value) {
    char encoded[8];
    cloud_io::StoreScalar(encoded, type, kSwap, value);
    const size_t size = cloud_io::ScalarSize(type);
    if (std::memcmp(at, encoded, size) != 0) {
      std::memcpy(at, encoded, size);
      *changed = true;
    }
  };
  for (int j = 0; j < 3; ++j) {
    const Field& f = fields_[xyz_[j]];
    char* first = data + FieldBase(xyz_[j]);
    const size_t step = FieldStep(xyz_[j]);
    for (Eigen::Index i = 0; i < replacement.size(); ++i) {
      std::optional<double> fitted = cloud_io::FitCoordinate(replacement.positions(i, j), f.type);
      if (!fitted) return cloud_io::CoordinateDoesNotFit(i, j, replacement.positions(i, j), f.type);
      store(first + static_cast<size_t>(i) * step, f.type, *fitted);
    }
  }
  if (rgb_ >= 0 && replacement.has_colors()) {
    char* first = data + FieldBase(rgb_);
    const size_t step = FieldStep(rgb_);
    for (Eigen::Index i = 0; i < replacement.size(); ++i) {
      char* at = first + static_cast<size_t>(i) * step;
      const uint32_t bits = PackRgb(cloud_io::LoadAs<uint32_t>(at, kSwap), replacement.colors, i);
      store(at, ScalarType::kUint32, static_cast<double>(bits));
    }
  }
  return Status::Ok();
}

Result<std::string> PcdFile::SerializeAscii(const PointCloud& replacement) const {
  const bool colors = rgb_ >= 0 && replacement.has_colors();
  // Which cloud value each token feeds: 0-2 x y z, 3 rgb, -1 none.
  std::vector<int> role;
  for (size_t f = 0; f < fields_.size(); ++f) {
    int r = -1;
    for (int j = 0; j < 3; ++j) {
      if (xyz_[j] == static_cast<int>(f)) r = j;
    }
    if (colors && rgb_ == static_cast<int>(f)) r = 3;
    role.insert(role.end(), fields_[f].count, r);
  }
  std::string out;
  out.reserve(bytes_.size() + bytes_.size() / 8);
  size_t copied = 0;
  auto splice = [&](std::string_view token, auto append) {
    const size_t begin = static_cast<size_t>(token.data() - bytes_.data());
    out.append(bytes_, copied, begin - copied);
    append();
    copied = begin + token.size();
  };
  PM_RETURN_IF_ERROR(WalkAsciiLines(
      [&](Eigen::Index point, const std::vector<std::string_view>& words, int64_t) -> Status {
        for (size_t t = 0; t < words.size(); ++t) {
          const int j = role[t];
          if (j < 0) continue;
          if (j == 3) {
            const ScalarType type = fields_[rgb_].type;
            const uint32_t old_bits =
                RgbBitsFromText(*cloud_io::ParseScalarText(words[t], type), type);
            const uint32_t bits = PackRgb(old_bits, replacement.colors, point);
            if (bits != old_bits) splice(words[t], [&] { AppendRgbText(&out, bits, type); });
            continue;
          }
          const ScalarType type = fields_[xyz_[j]].type;
          std::optional<double> fitted =
              cloud_io::FitCoordinate(replacement.positions(point, j), type);
          if (!fitted)
            return cloud_io::CoordinateDoesNotFit(point, j, replacement.positions(point, j), type);
          const double old_value = cloud_.positions(point, j);
          // Unchanged values keep their original text.
          if (*fitted == old_value && std::signbit(*fitted) == std::signbit(old_value)) continue;
          splice(words[t], [&] { cloud_io::AppendScalarText(&out, *fitted, type); });
        }
        return Status::Ok();
      }));
  out.append(bytes_, copied, std::string::npos);
  return out;
}

Result<std::string> PcdFile::Serialize(const PointCloud& replacement) const {
  bool changed = false;
  switch (data_) {
    case Data::kAscii:
      return SerializeAscii(replacement);
    case Data::kBinary: {
      std::string out = bytes_;
      PM_RETURN_IF_ERROR(StoreBinaryValues(replacement, out.data() + data_offset_, &changed));
      return out;
    }
    case Data::kBinaryCompressed: {
      std::string columns = columns_;
      PM_RETURN_IF_ERROR(StoreBinaryValues(replacement, columns.data(), &changed));
      // Unchanged data keeps the original compressed bytes.
      if (!changed) return bytes_;
      PM_ASSIGN_OR_RETURN(std::string compressed, LzfCompress(columns));
      std::string out = bytes_.substr(0, data_offset_);
      char sizes[8];
      cloud_io::StoreAs<uint32_t>(sizes, static_cast<uint32_t>(compressed.size()), kSwap);
      cloud_io::StoreAs<uint32_t>(sizes + 4, static_cast<uint32_t>(columns.size()), kSwap);
      out.append(sizes, 8);
      out += compressed;
      out.append(bytes_, trailing_, std::string::npos);
      return out;
    }
  }
  return Internal("unknown PCD data mode");
}

std::string PcdFile::Describe() const {
  std::string s = "pcd " + std::string(kDataNames[static_cast<int>(data_)]) + ", " +
                  std::to_string(points_) + " points (";
  for (size_t f = 0; f < fields_.size(); ++f) {
    if (f > 0) s += ' ';
    s += fields_[f].name;
  }
  s += ")";
  if (height_ > 1) s += ", organized " + std::to_string(width_) + "x" + std::to_string(height_);
  return s;
}

Result<std::string> PcdFile::SerializeNew(const PointCloud& cloud) {
  const bool colors = cloud.has_colors();
  const std::string n = std::to_string(cloud.size());
  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n";
  out += colors ? "FIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
                : "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  out += "WIDTH " + n + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + n + "\nDATA binary\n";
  const size_t stride = colors ? 16 : 12;
  const size_t header = out.size();
  out.resize(header + static_cast<size_t>(cloud.size()) * stride);
  for (Eigen::Index i = 0; i < cloud.size(); ++i) {
    char* p = out.data() + header + static_cast<size_t>(i) * stride;
    for (int j = 0; j < 3; ++j) {
      std::optional<double> fitted =
          cloud_io::FitCoordinate(cloud.positions(i, j), ScalarType::kFloat32);
      if (!fitted)
        return cloud_io::CoordinateDoesNotFit(i, j, cloud.positions(i, j), ScalarType::kFloat32);
      cloud_io::StoreAs<float>(p + 4 * j, static_cast<float>(*fitted), kSwap);
    }
    if (colors) cloud_io::StoreAs<uint32_t>(p + 12, PackRgb(0, cloud.colors, i), kSwap);
  }
  return out;
}

}  // namespace pointmark
