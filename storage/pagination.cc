#include "storage/pagination.h"

#include <charconv>

#include "storage/crypto.h"

namespace pointmark::storage {

Result<int> EffectivePageSize(int page_size) {
  if (page_size < 0) {
    return InvalidArgument("page_size is " + std::to_string(page_size) + ", must be >= 0");
  }
  if (page_size == 0) return kDefaultPageSize;
  return page_size > kMaxPageSize ? kMaxPageSize : page_size;
}

std::string EncodePageToken(std::string_view kind, int64_t last_seq) {
  return Base64UrlEncode(std::string(kind) + ":" + std::to_string(last_seq));
}

Result<int64_t> DecodePageToken(std::string_view kind, std::string_view token) {
  if (token.empty()) return int64_t{0};
  Result<std::string> raw = Base64UrlDecode(token);
  const std::string prefix = std::string(kind) + ":";
  if (!raw.ok() || raw->compare(0, prefix.size(), prefix) != 0) {
    return InvalidArgument("invalid page_token for this list call");
  }
  int64_t seq = 0;
  const char* begin = raw->data() + prefix.size();
  const char* end = raw->data() + raw->size();
  auto [ptr, ec] = std::from_chars(begin, end, seq);
  if (ec != std::errc() || ptr != end || begin == end || seq <= 0) {
    return InvalidArgument("invalid page_token for this list call");
  }
  return seq;
}

}  // namespace pointmark::storage
