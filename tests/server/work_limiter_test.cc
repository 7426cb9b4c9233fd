#include "server/work_limiter.h"

#include <gtest/gtest.h>

#include <atomic>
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

}  // namespace
}  // namespace pointmark::server
