#include "server/work_limiter.h"

#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

namespace pointmark::server {
namespace {

TEST(WorkLimiterTest, NeverMoreHoldersThanSlots) {
  WorkLimiter limiter(2);
  std::atomic<int> inside{0}, most{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 20; ++i) {
        auto slot = limiter.Acquire(nullptr);
        ASSERT_TRUE(slot.ok());
        int now = ++inside;
        int prev = most.load();
        while (now > prev && !most.compare_exchange_weak(prev, now)) {
        }
        std::this_thread::yield();
        --inside;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_LE(most.load(), 2);
  EXPECT_GE(most.load(), 1);
  EXPECT_EQ(limiter.in_use(), 0);
}

// Regression: a freed slot went to whichever thread locked the mutex first
// (a later arrival, or a waiter back from its poll), so under 8 concurrent
// Verify clients some requests were overtaken by dozens of later ones.
TEST(WorkLimiterTest, RegressionLaterArrivalsOvertookWaiters) {
  WorkLimiter limiter(1);
  auto held = limiter.Acquire(nullptr);
  ASSERT_TRUE(held.ok());
  constexpr int kWaiters = 6;
  std::mutex order_mu;
  std::vector<int> order;
  std::vector<std::thread> threads;
  for (int w = 0; w < kWaiters; ++w) {
    threads.emplace_back([&, w] {
      // A short poll, so the old code's waiters raced for every freed slot.
      auto slot = limiter.Acquire(nullptr, std::chrono::system_clock::time_point::max(),
                                  std::chrono::milliseconds(1));
      ASSERT_TRUE(slot.ok());
      std::lock_guard lock(order_mu);
      order.push_back(w);
    });
    // Waiter w is queued before waiter w + 1 arrives.
    while (limiter.waiting() < w + 1) std::this_thread::yield();
  }
  held->Release();
  for (auto& t : threads) t.join();
  std::vector<int> expected(kWaiters);
  for (int w = 0; w < kWaiters; ++w) expected[w] = w;
  EXPECT_EQ(order, expected);
  EXPECT_EQ(limiter.in_use(), 0);
  EXPECT_EQ(limiter.waiting(), 0);
}

TEST(WorkLimiterTest, TryAcquireDoesNotTakeASlotAWaiterIsQueuedFor) {
  WorkLimiter limiter(2);
  auto first = limiter.Acquire(nullptr);
  auto second = limiter.Acquire(nullptr);
  ASSERT_TRUE(first.ok() && second.ok());
  std::atomic<bool> done{false};
  std::thread waiter([&] {
    auto slot = limiter.Acquire(nullptr);
    ASSERT_TRUE(slot.ok());
    while (!done) std::this_thread::yield();
  });
  while (limiter.waiting() == 0) std::this_thread::yield();
  first->Release();
  // Either the waiter is still queued or it holds the freed slot: no slot for us.
  auto newcomer = limiter.TryAcquire();
  EXPECT_EQ(newcomer.status().code(), StatusCode::kResourceExhausted);
  done = true;
  waiter.join();
  EXPECT_TRUE(limiter.TryAcquire().ok());
}

TEST(WorkLimiterTest, WaiterStopsWhenCancelled) {
  WorkLimiter limiter(1);
  auto held = limiter.Acquire(nullptr);
  ASSERT_TRUE(held.ok());
  std::atomic<bool> cancel{false};
  std::thread canceller([&] {
    while (limiter.waiting() == 0) std::this_thread::yield();
    cancel = true;
  });
  auto waited =
      limiter.Acquire([&] { return cancel.load(); }, std::chrono::system_clock::time_point::max(),
                      std::chrono::milliseconds(1));
  canceller.join();
  ASSERT_FALSE(waited.ok());
  EXPECT_EQ(waited.status().code(), StatusCode::kCancelled);
}

TEST(WorkLimiterTest, WaiterStopsAtTheDeadlineAndOnClose) {
  WorkLimiter limiter(1);
  auto held = limiter.Acquire(nullptr);
  ASSERT_TRUE(held.ok());
  auto late = limiter.Acquire(nullptr, std::chrono::system_clock::now());
  EXPECT_EQ(late.status().code(), StatusCode::kDeadlineExceeded);
  std::thread closer([&] {
    while (limiter.waiting() == 0) std::this_thread::yield();
    limiter.Close();
  });
  auto closed = limiter.Acquire(nullptr);
  closer.join();
  EXPECT_EQ(closed.status().code(), StatusCode::kUnavailable);
}

TEST(WorkLimiterTest, ReleasedSlotIsReusedAndTryAcquireDoesNotWait) {
  WorkLimiter limiter(1);
  {
    auto a = limiter.TryAcquire();
    ASSERT_TRUE(a.ok());
    auto b = limiter.TryAcquire();
    EXPECT_EQ(b.status().code(), StatusCode::kResourceExhausted);
  }
  EXPECT_EQ(limiter.in_use(), 0);
  auto c = limiter.TryAcquire();
  EXPECT_TRUE(c.ok());
  WorkLimiter::Slot moved = std::move(c).value();
  EXPECT_EQ(limiter.in_use(), 1);
  moved.Release();
  EXPECT_EQ(limiter.in_use(), 0);
}

// The server returns freed heap to the OS here (heap_release.h): the hook must
// run once per released slot, with the slot already free, and never for a
// moved-from or empty holder.
TEST(WorkLimiterTest, AfterReleaseRunsOncePerSlotWithTheSlotAlreadyFree) {
  int calls = 0;
  int in_use_seen = -1;
  WorkLimiter* self = nullptr;
  WorkLimiter limiter(1, [&] {
    ++calls;
    in_use_seen = self->in_use();
  });
  self = &limiter;
  {
    auto a = limiter.TryAcquire();
    ASSERT_TRUE(a.ok());
    WorkLimiter::Slot moved = std::move(a).value();
    EXPECT_EQ(calls, 0);
    moved.Release();
    EXPECT_EQ(calls, 1);
    EXPECT_EQ(in_use_seen, 0);
    moved.Release();  // already empty
  }
  EXPECT_EQ(calls, 1);
  {
    auto b = limiter.Acquire({});
    ASSERT_TRUE(b.ok());
  }
  EXPECT_EQ(calls, 2);
}

}  // namespace
}  // namespace pointmark::server
