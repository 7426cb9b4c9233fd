// Assembling a streamed upload: one header message, then data chunks.
//
// The rules, enforced as messages arrive so a bad stream is refused early:
// the header comes first and once; a declared size above the limit is refused
// before any data; the running total may not pass the limit (nor the declared
// size); at the end there must have been a header and at least one byte, and
// the total must equal a declared size.
//
// Not thread-safe: one stream, one thread.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "base/status.h"

namespace pointmark::server {

class UploadBuffer {
 public:
  // `max_bytes` >= 1: the largest upload accepted.
  explicit UploadBuffer(uint64_t max_bytes) : max_bytes_(max_bytes) {}

  // The header arrived, declaring `declared_size` bytes (0: not declared).
  // kInvalidArgument for a second header; kResourceExhausted for a declared
  // size above the limit.
  Status OnHeader(uint64_t declared_size);
  // kInvalidArgument before the header or past the declared size;
  // kResourceExhausted past the limit.
  Status OnChunk(std::string_view data);
  // The stream ended. kInvalidArgument without a header, without data, or
  // with fewer bytes than declared.
  Status Finish() const;

  bool has_header() const { return has_header_; }
  uint64_t size() const { return bytes_.size(); }
  // The upload; the buffer is empty afterwards.
  std::string TakeBytes() { return std::move(bytes_); }

 private:
  uint64_t max_bytes_;
  uint64_t declared_ = 0;
  bool has_header_ = false;
  std::string bytes_;
};

}  // namespace pointmark::server
