// A counting semaphore for the heavy steps (parse + Embed/Verify + serialize).
//
// A burst of uploads queues here instead of running N eigen solves at once and
// exhausting memory. The queue is first come, first served: a freed slot goes
// to the oldest waiter, never to a later arrival (without that, 8 concurrent
// Verify clients saw p99 latency 6x the p50; docs/performance.md, "Server").
// Waiters give up when their caller cancels or their deadline passes, and all
// of them when the server shuts down.
//
// Thread safety: all methods may be called from any thread.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>

#include "base/status.h"

namespace pointmark::server {

class WorkLimiter {
 public:
  // `slots` >= 1 concurrent holders. `after_release`, when set, runs on the
  // releasing thread after each slot is given back, outside the lock (the
  // server returns the step's freed heap to the OS there: heap_release.h).
  explicit WorkLimiter(int slots, std::function<void()> after_release = {});

  // RAII holder of one slot; empty (ok() false) when Acquire failed.
  class Slot {
   public:
    Slot() = default;
    Slot(Slot&& other) noexcept : owner_(other.owner_) { other.owner_ = nullptr; }
    Slot& operator=(Slot&& other) noexcept;
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;
    ~Slot() { Release(); }
    void Release();

   private:
    friend class WorkLimiter;
    explicit Slot(WorkLimiter* owner) : owner_(owner) {}
    WorkLimiter* owner_ = nullptr;
  };

  // Waits for a free slot and its turn. Fails with kCancelled when `cancelled` returns true
  // (polled every `poll` while waiting), kDeadlineExceeded at `deadline`, and
  // kUnavailable once Close() was called.
  Result<Slot> Acquire(
      const std::function<bool()>& cancelled,
      std::chrono::system_clock::time_point deadline = std::chrono::system_clock::time_point::max(),
      std::chrono::milliseconds poll = std::chrono::milliseconds(50));

  // A slot now or kResourceExhausted ("all 32 slots are busy"); never waits,
  // and never takes a slot that a waiter is queued for.
  Result<Slot> TryAcquire();

  // Wakes every waiter with kUnavailable; holders keep their slots.
  void Close();

  int slots() const { return slots_; }
  int in_use() const;
  int waiting() const;

 private:
  void ReleaseOne();
  const int slots_;
  const std::function<void()> after_release_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  int in_use_ = 0;
  std::deque<uint64_t> queue_;  // tickets of the waiters, oldest first
  uint64_t next_ticket_ = 0;
  bool closed_ = false;
};

}  // namespace pointmark::server
