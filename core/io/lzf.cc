#include "core/io/lzf.h"

#include <lzf.h>

#include <limits>

namespace pointmark {

namespace {
constexpr size_t kMaxBlock = std::numeric_limits<unsigned int>::max();
}  // namespace

Result<std::string> LzfDecompress(std::string_view compressed, size_t size) {
  if (size == 0 && compressed.empty()) return std::string();
  // liblzf reads the first control byte unconditionally, so an empty stream must
  // not reach it.
  if (compressed.empty()) {
    return InvalidArgument("empty LZF stream cannot hold " + std::to_string(size) + " bytes");
  }
  if (size > kMaxBlock || compressed.size() > kMaxBlock) {
    return InvalidArgument("LZF block of " + std::to_string(size) + " bytes exceeds 4 GiB");
  }
  if (size / kLzfMaxExpansion > compressed.size()) {
    return InvalidArgument(std::to_string(compressed.size()) + " LZF bytes cannot decode to " +
                           std::to_string(size) + " bytes");
  }
  std::string out(size, '\0');
  const unsigned int n =
      lzf_decompress(compressed.data(), static_cast<unsigned int>(compressed.size()), out.data(),
                     static_cast<unsigned int>(size));
  if (n == 0 && size > 0) {
    return InvalidArgument("corrupt LZF stream (or it decodes to more than " +
                           std::to_string(size) + " bytes)");
  }
  if (n != size) {
    return InvalidArgument("LZF stream decodes to " + std::to_string(n) + " bytes, expected " +
                           std::to_string(size));
  }
  return out;
}

Result<std::string> LzfCompress(std::string_view data) {
  if (data.empty()) return std::string();
  // Worst case is one control byte per 32 literals; leave slack for rounding.
  const size_t capacity = data.size() + data.size() / 16 + 64;
  if (capacity > kMaxBlock) {
    return InvalidArgument("LZF block of " + std::to_string(data.size()) + " bytes exceeds 4 GiB");
  }
  std::string out(capacity, '\0');
  const unsigned int n = lzf_compress(data.data(), static_cast<unsigned int>(data.size()),
                                      out.data(), static_cast<unsigned int>(capacity));
  if (n == 0) return Internal("lzf_compress failed on " + std::to_string(data.size()) + " bytes");
  out.resize(n);
  return out;
}

}  // namespace pointmark
