#include "evidence/base64.h"

#include <cstdint>

namespace pointmark::evidence {
namespace {

constexpr char kAlphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

int Base64Value(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

}  // namespace

std::string Base64Encode(std::string_view raw) {
  std::string out;
  out.reserve(4 * ((raw.size() + 2) / 3));
  for (size_t i = 0; i < raw.size(); i += 3) {
    const size_t left = raw.size() - i;
    uint32_t v = static_cast<uint8_t>(raw[i]) << 16;
    if (left > 1) v |= static_cast<uint8_t>(raw[i + 1]) << 8;
    if (left > 2) v |= static_cast<uint8_t>(raw[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += left > 1 ? kAlphabet[(v >> 6) & 63] : '=';
    out += left > 2 ? kAlphabet[v & 63] : '=';
  }
  return out;
}

Result<std::string> Base64Decode(std::string_view text, std::string_view what) {
  const std::string bad = std::string(what) + ": not valid base64";
  if (text.size() % 4 != 0) return InvalidArgument(bad + " (length not a multiple of 4)");
  size_t padding = 0;
  while (padding < 2 && padding < text.size() && text[text.size() - 1 - padding] == '=') {
    ++padding;
  }
  std::string out;
  out.reserve(text.size() / 4 * 3);
  uint32_t acc = 0;
  for (size_t i = 0; i < text.size() - padding; ++i) {
    const int v = Base64Value(text[i]);
    if (v < 0) return InvalidArgument(bad + " (character at " + std::to_string(i) + ")");
    acc = (acc << 6) | static_cast<uint32_t>(v);
    if (i % 4 == 3) {
      out += static_cast<char>((acc >> 16) & 255);
      out += static_cast<char>((acc >> 8) & 255);
      out += static_cast<char>(acc & 255);
      acc = 0;
    }
  }
  if (padding == 2) {
    if ((acc & 15) != 0) return InvalidArgument(bad + " (non-zero padding bits)");
    out += static_cast<char>((acc >> 4) & 255);
  } else if (padding == 1) {
    if ((acc & 3) != 0) return InvalidArgument(bad + " (non-zero padding bits)");
    out += static_cast<char>((acc >> 10) & 255);
    out += static_cast<char>((acc >> 2) & 255);
  }
  return out;
}

}  // namespace pointmark::evidence
