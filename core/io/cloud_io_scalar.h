// Scalar value types of the binary point-cloud formats (PLY and PCD): sizes,
// names, loads and stores in either byte order, and the conversions applied
// when a replaced value is written back in the file's own type.
//
// Internal to the cloud_io codecs; not part of the public API.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>

#include "base/status.h"

namespace pointmark::cloud_io {

enum class ScalarType : uint8_t {
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kInt64,  // PCD only (TYPE I/U with SIZE 8); PLY has no 64-bit integers.
  kUint64,
  kFloat32,
  kFloat64,
};

int ScalarSize(ScalarType type);
bool IsIntegerType(ScalarType type);
// The PLY spelling ("char", "uchar", ..., "double"); int64 types print as "int64"/"uint64".
std::string_view ScalarTypeName(ScalarType type);
// Accepts the PLY names and their sized aliases (char/int8, uchar/uint8, short/int16,
// ushort/uint16, int/int32, uint/uint32, float/float32, double/float64).
std::optional<ScalarType> ParsePlyScalarType(std::string_view name);
// PCD TYPE letter (I, U, F) and SIZE in bytes.
std::optional<ScalarType> PcdScalarType(char type, int size);

// Calls `f(T{})` with the C++ type that `type` denotes, so loops over values can
// be instantiated per type instead of switching per value.
template <typename F>
decltype(auto) VisitScalarType(ScalarType type, F&& f) {
  switch (type) {
    case ScalarType::kInt8:
      return f(int8_t{});
    case ScalarType::kUint8:
      return f(uint8_t{});
    case ScalarType::kInt16:
      return f(int16_t{});
    case ScalarType::kUint16:
      return f(uint16_t{});
    case ScalarType::kInt32:
      return f(int32_t{});
    case ScalarType::kUint32:
      return f(uint32_t{});
    case ScalarType::kInt64:
      return f(int64_t{});
    case ScalarType::kUint64:
      return f(uint64_t{});
    case ScalarType::kFloat32:
      return f(float{});
    case ScalarType::kFloat64:
      return f(double{});
  }
  return f(double{});
}

// True when values stored with `big_endian` must be byte-swapped on this machine.
constexpr bool NeedsSwap(bool big_endian) {
  return big_endian != (std::endian::native == std::endian::big);
}

template <typename T>
T LoadAs(const char* p, bool swap) {
  using U = std::conditional_t<
      sizeof(T) == 1, uint8_t,
      std::conditional_t<sizeof(T) == 2, uint16_t,
                         std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>>>;
  U bits;
  std::memcpy(&bits, p, sizeof(T));
  if constexpr (sizeof(T) == 2) {
    if (swap) bits = __builtin_bswap16(bits);
  } else if constexpr (sizeof(T) == 4) {
    if (swap) bits = __builtin_bswap32(bits);
  } else if constexpr (sizeof(T) == 8) {
    if (swap) bits = __builtin_bswap64(bits);
  }
  return std::bit_cast<T>(bits);
}

template <typename T>
void StoreAs(char* p, T value, bool swap) {
  using U = std::conditional_t<
      sizeof(T) == 1, uint8_t,
      std::conditional_t<sizeof(T) == 2, uint16_t,
                         std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>>>;
  U bits = std::bit_cast<U>(value);
  if constexpr (sizeof(T) == 2) {
    if (swap) bits = __builtin_bswap16(bits);
  } else if constexpr (sizeof(T) == 4) {
    if (swap) bits = __builtin_bswap32(bits);
  } else if constexpr (sizeof(T) == 8) {
    if (swap) bits = __builtin_bswap64(bits);
  }
  std::memcpy(p, &bits, sizeof(T));
}

// One value of `type` at `p` (ScalarSize(type) readable bytes), as a double.
double LoadScalar(const char* p, ScalarType type, bool swap);
// Stores `value`, which must be exactly representable in `type` (see the Fit
// functions below), at `p`.
void StoreScalar(char* p, ScalarType type, bool swap, double value);

// out[i] = the value of `type` at first + i * stride, for i < n: one column of
// an array of fixed-size records, loaded without per-value dispatch.
void LoadStridedColumn(ScalarType type, bool swap, const char* first, size_t stride, size_t n,
                       double* out);

// A finite coordinate converted to `type`: rounded to nearest for integer types,
// nullopt when it falls outside the type's range (coordinates are never clamped:
// that would move a point silently).
std::optional<double> FitCoordinate(double value, ScalarType type);
// Whether a finite coordinate read from a field of `type` is held exactly and
// can be written back as it was: false only for 64-bit integers of magnitude
// 2^53 or more, which a double may round (2^64 - 1 reads as 2^64 and fits no
// uint64; 2^53 + 1 reads as 2^53).
bool CoordinateIsExact(double value, ScalarType type);
// Why CoordinateIsExact refused a coordinate: "point 2: z = 1.8446744073709552e+19
// in a uint64 field is not below 2^53, where a double stops holding every integer".
std::string InexactCoordinateMessage(int64_t point, int axis, double value, ScalarType type);
// The kInvalidArgument of a coordinate FitCoordinate refused, in a message of
// bounded length: "point 9: z = -8.5e+302 does not fit the file's float
// coordinates". `axis` is 0, 1 or 2.
Status CoordinateDoesNotFit(int64_t point, int axis, double value, ScalarType type);
// A finite color channel converted to `type`: rounded and clamped to the range of
// integer types, clamped to the finite range of float.
double FitChannel(double value, ScalarType type);

}  // namespace pointmark::cloud_io
