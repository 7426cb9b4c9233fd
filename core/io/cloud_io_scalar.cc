#include "core/io/cloud_io_scalar.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pointmark::cloud_io {

int ScalarSize(ScalarType type) {
  return VisitScalarType(type, [](auto tag) { return static_cast<int>(sizeof(tag)); });
}

bool IsIntegerType(ScalarType type) {
  return type != ScalarType::kFloat32 && type != ScalarType::kFloat64;
}

std::string_view ScalarTypeName(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
      return "char";
    case ScalarType::kUint8:
      return "uchar";
    case ScalarType::kInt16:
      return "short";
    case ScalarType::kUint16:
      return "ushort";
    case ScalarType::kInt32:
      return "int";
    case ScalarType::kUint32:
      return "uint";
    case ScalarType::kInt64:
      return "int64";
    case ScalarType::kUint64:
      return "uint64";
    case ScalarType::kFloat32:
      return "float";
    case ScalarType::kFloat64:
      return "double";
  }
  return "?";
}

std::optional<ScalarType> ParsePlyScalarType(std::string_view name) {
  struct Entry {
    std::string_view name;
    ScalarType type;
  };
  static constexpr Entry kTable[] = {
      {"char", ScalarType::kInt8},      {"int8", ScalarType::kInt8},
      {"uchar", ScalarType::kUint8},    {"uint8", ScalarType::kUint8},
      {"short", ScalarType::kInt16},    {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUint16},  {"uint16", ScalarType::kUint16},
      {"int", ScalarType::kInt32},      {"int32", ScalarType::kInt32},
      {"uint", ScalarType::kUint32},    {"uint32", ScalarType::kUint32},
      {"float", ScalarType::kFloat32},  {"float32", ScalarType::kFloat32},
      {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64},
  };
  for (const Entry& e : kTable) {
    if (e.name == name) return e.type;
  }
  return std::nullopt;
}

std::optional<ScalarType> PcdScalarType(char type, int size) {
  switch (type) {
    case 'I':
      if (size == 1) return ScalarType::kInt8;
      if (size == 2) return ScalarType::kInt16;
      if (size == 4) return ScalarType::kInt32;
      if (size == 8) return ScalarType::kInt64;
      break;
    case 'U':
      if (size == 1) return ScalarType::kUint8;
      if (size == 2) return ScalarType::kUint16;
      if (size == 4) return ScalarType::kUint32;
      if (size == 8) return ScalarType::kUint64;
      break;
    case 'F':
      if (size == 4) return ScalarType::kFloat32;
      if (size == 8) return ScalarType::kFloat64;
      break;
    default:
      break;
  }
  return std::nullopt;
}

double LoadScalar(const char* p, ScalarType type, bool swap) {
  return VisitScalarType(
      type, [&](auto tag) { return static_cast<double>(LoadAs<decltype(tag)>(p, swap)); });
}

void StoreScalar(char* p, ScalarType type, bool swap, double value) {
  VisitScalarType(type, [&](auto tag) {
    using T = decltype(tag);
    StoreAs<T>(p, static_cast<T>(value), swap);
  });
}

namespace {

template <typename T, bool kSwap>
void LoadStrided(const char* first, size_t stride, size_t n, double* out) {
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<double>(LoadAs<T>(first + i * stride, kSwap));
}

}  // namespace

void LoadStridedColumn(ScalarType type, bool swap, const char* first, size_t stride, size_t n,
                       double* out) {
  VisitScalarType(type, [&](auto tag) {
    using T = decltype(tag);
    if (swap) {
      LoadStrided<T, true>(first, stride, n, out);
    } else {
      LoadStrided<T, false>(first, stride, n, out);
    }
  });
}

namespace {

// Whether an integral double is a value of integer type T. The upper bound is
// 2^digits (exact in double, one past the largest value) because T's maximum
// itself is not representable for 64-bit types.
template <typename T>
bool IntegerInRange(double rounded) {
  constexpr double lo = static_cast<double>(std::numeric_limits<T>::lowest());
  constexpr double hi_exclusive =
      static_cast<double>(uint64_t{1} << (std::numeric_limits<T>::digits - 1)) * 2.0;
  return rounded >= lo && rounded < hi_exclusive;
}

}  // namespace

constexpr const char* kAxes[3] = {"x", "y", "z"};

bool CoordinateIsExact(double value, ScalarType type) {
  constexpr double kExactLimit = 9007199254740992.0;  // 2^53
  const bool wide = type == ScalarType::kInt64 || type == ScalarType::kUint64;
  // Strict: 2^53 + 1 reads as 2^53, so only values below it are known exact.
  return !wide || std::abs(value) < kExactLimit;
}

std::string InexactCoordinateMessage(int64_t point, int axis, double value, ScalarType type) {
  return "point " + std::to_string(point) + ": " + kAxes[axis] + " = " + FormatNumber(value) +
         " in a " + std::string(ScalarTypeName(type)) +
         " field is not below 2^53, where a double stops holding every integer";
}

Status CoordinateDoesNotFit(int64_t point, int axis, double value, ScalarType type) {
  return InvalidArgument("point " + std::to_string(point) + ": " + kAxes[axis] + " = " +
                         FormatNumber(value) + " does not fit the file's " +
                         std::string(ScalarTypeName(type)) + " coordinates");
}

std::optional<double> FitCoordinate(double value, ScalarType type) {
  if (!std::isfinite(value)) return std::nullopt;
  return VisitScalarType(type, [&](auto tag) -> std::optional<double> {
    using T = decltype(tag);
    if constexpr (std::is_floating_point_v<T>) {
      if (std::abs(value) > static_cast<double>(std::numeric_limits<T>::max())) return std::nullopt;
      return static_cast<double>(static_cast<T>(value));
    } else {
      const double r = std::round(value);
      if (!IntegerInRange<T>(r)) return std::nullopt;
      return r;
    }
  });
}

double FitChannel(double value, ScalarType type) {
  return VisitScalarType(type, [&](auto tag) -> double {
    using T = decltype(tag);
    constexpr double lo = static_cast<double>(std::numeric_limits<T>::lowest());
    constexpr double hi = static_cast<double>(std::numeric_limits<T>::max());
    if constexpr (std::is_floating_point_v<T>) {
      return static_cast<double>(static_cast<T>(std::clamp(value, lo, hi)));
    } else if constexpr (sizeof(T) < 8) {
      return std::clamp(std::round(value), lo, hi);
    } else {
      // hi is not exact for 64-bit types; clamp below it to a representable value.
      const double r = std::round(value);
      if (r < lo) return lo;
      if (!IntegerInRange<T>(r)) return std::nextafter(hi, 0.0);
      return r;
    }
  });
}

}  // namespace pointmark::cloud_io
