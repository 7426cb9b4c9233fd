#include "core/io/xyz_file.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/io/cloud_io_text.h"

namespace pointmark {

namespace {

std::string LinePlace(int64_t line) { return "line " + std::to_string(line) + ": "; }

// Whether a line holds a point (not blank, not a '#' comment).
bool IsPointLine(std::string_view line) {
  size_t i = 0;
  while (i < line.size() && cloud_io::IsSeparator(line[i])) ++i;
  return i < line.size() && line[i] != '#';
}

// The first three tokens of a point line, or how many there were.
int FirstThreeTokens(std::string_view line, std::string_view tokens[3]) {
  cloud_io::TokenCursor cursor(line, 0, 0);
  int found = 0;
  while (found < 3 && cursor.Next(&tokens[found])) ++found;
  return found;
}

}  // namespace

Result<XyzFile> XyzFile::Parse(std::string_view bytes, const CloudReadOptions& options) {
  XyzFile file;
  file.bytes_.assign(bytes);
  std::vector<double> values;
  cloud_io::LineCursor lines(file.bytes_);
  std::string_view line;
  static constexpr const char* kAxes[3] = {"x", "y", "z"};
  while (lines.Next(&line)) {
    if (!IsPointLine(line)) continue;
    const int64_t n = lines.line_number();
    const int64_t columns = static_cast<int64_t>(cloud_io::SplitWords(line).size());
    if (columns < 3) {
      return InvalidArgument(LinePlace(n) + "expected at least 3 columns (x y z), found " +
                             std::to_string(columns));
    }
    const int64_t point = static_cast<int64_t>(values.size() / 3);
    if (options.max_points >= 0 && point >= options.max_points) {
      return ResourceExhausted(LinePlace(n) + "more than the limit of " +
                               std::to_string(options.max_points) + " points");
    }
    std::string_view tokens[3];
    FirstThreeTokens(line, tokens);
    for (int j = 0; j < 3; ++j) {
      std::optional<double> v = cloud_io::ParseDouble(tokens[j]);
      if (!v) {
        return InvalidArgument(LinePlace(n) + std::string(kAxes[j]) + " value " + Quote(tokens[j]) +
                               " is not a number");
      }
      if (!std::isfinite(*v)) {
        return InvalidArgument(LinePlace(n) + "point " + std::to_string(point) +
                               " has a non-finite coordinate (" + kAxes[j] + " = " +
                               std::string(tokens[j]) + ")");
      }
      values.push_back(*v);
    }
    file.min_columns_ = point == 0 ? columns : std::min(file.min_columns_, columns);
    file.max_columns_ = std::max(file.max_columns_, columns);
  }
  if (values.empty()) {
    return InvalidArgument(LinePlace(std::max<int64_t>(1, lines.line_number())) +
                           "no points in the file: the cloud is empty");
  }
  const auto count = static_cast<Eigen::Index>(values.size() / 3);
  file.cloud_.positions =
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(values.data(),
                                                                                  count, 3);
  return file;
}

Result<std::string> XyzFile::Serialize(const PointCloud& replacement) const {
  std::string out;
  out.reserve(bytes_.size() + bytes_.size() / 8);
  size_t copied = 0;
  Eigen::Index point = 0;
  cloud_io::LineCursor lines(bytes_);
  std::string_view line;
  while (lines.Next(&line)) {
    if (!IsPointLine(line)) continue;
    std::string_view tokens[3];
    FirstThreeTokens(line, tokens);
    for (int j = 0; j < 3; ++j) {
      const double value = replacement.positions(point, j);
      // Unchanged values keep their original text.
      if (value == cloud_.positions(point, j) &&
          std::signbit(value) == std::signbit(cloud_.positions(point, j))) {
        continue;
      }
      const size_t begin = static_cast<size_t>(tokens[j].data() - bytes_.data());
      out.append(bytes_, copied, begin - copied);
      cloud_io::AppendScalarText(&out, value, cloud_io::ScalarType::kFloat64);
      copied = begin + tokens[j].size();
    }
    ++point;
  }
  out.append(bytes_, copied, std::string::npos);
  return out;
}

std::string XyzFile::Describe() const {
  std::string s = "xyz, " + std::to_string(cloud_.size()) + " points, ";
  if (min_columns_ == max_columns_) {
    s += std::to_string(min_columns_) + " columns";
  } else {
    s += std::to_string(min_columns_) + " to " + std::to_string(max_columns_) + " columns";
  }
  return s;
}

Result<std::string> XyzFile::SerializeNew(const PointCloud& cloud) {
  std::string out;
  const bool colors = cloud.has_colors();
  for (Eigen::Index v = 0; v < cloud.size(); ++v) {
    for (int j = 0; j < 3; ++j) {
      std::optional<double> fitted =
          cloud_io::FitCoordinate(cloud.positions(v, j), cloud_io::ScalarType::kFloat32);
      if (!fitted) {
        return cloud_io::CoordinateDoesNotFit(v, j, cloud.positions(v, j),
                                              cloud_io::ScalarType::kFloat32);
      }
      if (j > 0) out += ' ';
      cloud_io::AppendScalarText(&out, *fitted, cloud_io::ScalarType::kFloat32);
    }
    if (colors) {
      for (int j = 0; j < 3; ++j) {
        out += ' ';
        cloud_io::AppendScalarText(
            &out, cloud_io::FitChannel(cloud.colors(v, j), cloud_io::ScalarType::kUint8),
            cloud_io::ScalarType::kUint8);
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace pointmark
