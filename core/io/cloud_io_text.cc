#include "core/io/cloud_io_text.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <system_error>

namespace pointmark::cloud_io {

bool LineCursor::Next(std::string_view* line) {
  if (pos_ >= text_.size()) return false;
  const size_t end = text_.find('\n', pos_);
  size_t stop = end == std::string_view::npos ? text_.size() : end;
  terminated_ = end != std::string_view::npos;
  *line = text_.substr(pos_, stop - pos_);
  if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
  pos_ = terminated_ ? end + 1 : text_.size();
  ++line_number_;
  return true;
}

bool TokenCursor::Next(std::string_view* token) {
  const size_t n = text_.size();
  while (pos_ < n && (IsSeparator(text_[pos_]) || text_[pos_] == '\n')) {
    if (text_[pos_] == '\n') ++line_;
    ++pos_;
  }
  if (pos_ >= n) return false;
  token_line_ = line_;
  const size_t begin = pos_;
  while (pos_ < n && !IsSeparator(text_[pos_]) && text_[pos_] != '\n') ++pos_;
  *token = text_.substr(begin, pos_ - begin);
  return true;
}

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSeparator(line[i])) ++i;
    const size_t begin = i;
    while (i < line.size() && !IsSeparator(line[i])) ++i;
    if (i > begin) words.push_back(line.substr(begin, i - begin));
  }
  return words;
}

namespace {

// std::from_chars rejects a leading '+', which some writers emit.
std::string_view StripPlus(std::string_view token) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-' && token[1] != '+') {
    token.remove_prefix(1);
  }
  return token;
}

template <typename T>
std::optional<T> ParseWhole(std::string_view token) {
  token = StripPlus(token);
  T value{};
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, value);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}

}  // namespace

std::optional<double> ParseDouble(std::string_view token) { return ParseWhole<double>(token); }

std::optional<uint64_t> ParseUint64(std::string_view token) {
  if (token.empty() || token[0] == '-' || token[0] == '+') return std::nullopt;
  return ParseWhole<uint64_t>(token);
}

std::optional<double> ParseScalarText(std::string_view token, ScalarType type) {
  if (type == ScalarType::kFloat32) {
    std::optional<float> f = ParseWhole<float>(token);
    if (!f) return std::nullopt;
    return static_cast<double>(*f);
  }
  if (type == ScalarType::kFloat64) return ParseDouble(token);
  // Integers: exact parse first (64-bit values are exact below 2^53), then integral
  // decimals such as "255.0" that some writers emit for integer properties.
  const bool is_signed = type == ScalarType::kInt8 || type == ScalarType::kInt16 ||
                         type == ScalarType::kInt32 || type == ScalarType::kInt64;
  std::optional<double> value;
  if (is_signed) {
    if (std::optional<int64_t> i = ParseWhole<int64_t>(token)) value = static_cast<double>(*i);
  } else if (std::optional<uint64_t> u = ParseUint64(token)) {
    value = static_cast<double>(*u);
  }
  if (!value) {
    value = ParseDouble(token);
    if (!value || !std::isfinite(*value) || std::round(*value) != *value) return std::nullopt;
  }
  std::optional<double> fitted = FitCoordinate(*value, type);
  if (!fitted || *fitted != *value) return std::nullopt;
  return value;
}

void AppendScalarText(std::string* out, double value, ScalarType type) {
  char buf[64];
  std::to_chars_result r;
  switch (type) {
    case ScalarType::kFloat32:
      r = std::to_chars(buf, buf + sizeof(buf), static_cast<float>(value));
      break;
    case ScalarType::kFloat64:
      r = std::to_chars(buf, buf + sizeof(buf), value);
      break;
    case ScalarType::kUint64:
      r = std::to_chars(buf, buf + sizeof(buf), static_cast<uint64_t>(value));
      break;
    default:
      r = std::to_chars(buf, buf + sizeof(buf), static_cast<int64_t>(value));
      break;
  }
  out->append(buf, r.ptr);
}

}  // namespace pointmark::cloud_io
