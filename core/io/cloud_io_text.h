// Text scanning shared by the cloud_io codecs: line and token cursors that
// count lines (for error messages), strict number parsing and shortest
// round-trip number printing.
//
// Internal to the cloud_io codecs; not part of the public API.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/io/cloud_io_scalar.h"

namespace pointmark::cloud_io {

// Separators inside a line: space, tab, and the '\r' of CRLF line ends.
inline bool IsSeparator(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

// Walks `text` line by line. Lines are split at '\n'; a trailing '\r' is not
// part of the line returned.
class LineCursor {
 public:
  explicit LineCursor(std::string_view text, size_t pos = 0) : text_(text), pos_(pos) {}

  // The next line, or false at the end of the text.
  bool Next(std::string_view* line);
  // 1-based number of the line last returned by Next().
  int64_t line_number() const { return line_number_; }
  // Offset just past the last line returned (past its '\n').
  size_t pos() const { return pos_; }
  // Whether the last line returned ended with '\n' (false for an unterminated last line).
  bool terminated() const { return terminated_; }

 private:
  std::string_view text_;
  size_t pos_;
  int64_t line_number_ = 0;
  bool terminated_ = false;
};

// Walks the whitespace-separated tokens of `text` from `pos`, across lines.
class TokenCursor {
 public:
  // `line` is the number of the line that `pos` is on.
  TokenCursor(std::string_view text, size_t pos, int64_t line)
      : text_(text), pos_(pos), line_(line), token_line_(line) {}

  // The next token (a view into the text), or false when only whitespace remains.
  bool Next(std::string_view* token);
  // Line of the token last returned (the starting line before any), so that an
  // error at the end of the data names the last line that had data.
  int64_t line() const { return token_line_; }
  size_t pos() const { return pos_; }

 private:
  std::string_view text_;
  size_t pos_;
  int64_t line_;
  int64_t token_line_;
};

// The tokens of one line.
std::vector<std::string_view> SplitWords(std::string_view line);

// The whole token as a number. Accepts a leading '+', "nan" and "inf"; rejects
// trailing characters and out-of-range magnitudes.
std::optional<double> ParseDouble(std::string_view token);
// The whole token as a non-negative decimal integer.
std::optional<uint64_t> ParseUint64(std::string_view token);
// The whole token as a value of `type`: floats parsed at the type's own
// precision, integers required to be integral and in range.
std::optional<double> ParseScalarText(std::string_view token, ScalarType type);

// Appends `value` (representable in `type`) in the shortest form that parses
// back to the same value of `type`.
void AppendScalarText(std::string* out, double value, ScalarType type);

}  // namespace pointmark::cloud_io
