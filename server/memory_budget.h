// A server-wide byte budget for upload buffers. Each Embed/Verify/Identify
// stream reserves its bytes as they arrive and keeps them until the call ends,
// so that max_streams x max_upload_bytes (8 GiB with the defaults) can never
// be buffered at once: past the budget a stream is refused with
// kResourceExhausted, which clients retry.
//
// Thread safety: MemoryBudget is thread-safe; a Reservation belongs to one call.
#pragma once

#include <cstdint>
#include <mutex>

#include "base/status.h"

namespace pointmark::server {

class MemoryBudget {
 public:
  // `capacity_bytes` >= 1.
  explicit MemoryBudget(uint64_t capacity_bytes) : capacity_(capacity_bytes) {}

  // Bytes held by one call; returned to the budget on destruction.
  class Reservation {
   public:
    explicit Reservation(MemoryBudget* budget) : budget_(budget) {}
    ~Reservation();
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;
    // Grows the reservation to `total` bytes (never shrinks it);
    // kResourceExhausted, holding what it held, when the budget cannot cover it.
    Status GrowTo(uint64_t total);
    uint64_t bytes() const { return bytes_; }

   private:
    MemoryBudget* budget_;
    uint64_t bytes_ = 0;
  };

  uint64_t capacity() const { return capacity_; }
  uint64_t in_use() const;

 private:
  Status Take(uint64_t n);
  void Give(uint64_t n);
  const uint64_t capacity_;
  mutable std::mutex mu_;
  uint64_t used_ = 0;
};

}  // namespace pointmark::server
