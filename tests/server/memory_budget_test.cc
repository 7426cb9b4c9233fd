#include "server/memory_budget.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace pointmark::server {
namespace {

TEST(MemoryBudgetTest, ReservationsGrowUntilTheCapacityAndReturnOnDestruction) {
  MemoryBudget budget(100);
  {
    MemoryBudget::Reservation a(&budget);
    EXPECT_TRUE(a.GrowTo(60).ok());
    EXPECT_TRUE(a.GrowTo(40).ok());  // never shrinks
    EXPECT_EQ(a.bytes(), 60u);
    MemoryBudget::Reservation b(&budget);
    const Status s = b.GrowTo(41);
    EXPECT_EQ(s.code(), StatusCode::kResourceExhausted);
    EXPECT_NE(s.message().find("budget (100 bytes, 60 in use"), std::string::npos) << s.message();
    EXPECT_EQ(b.bytes(), 0u);  // a refused growth keeps what it held
    EXPECT_TRUE(b.GrowTo(40).ok());
    EXPECT_EQ(budget.in_use(), 100u);
  }
  EXPECT_EQ(budget.in_use(), 0u);
}

TEST(MemoryBudgetTest, ConcurrentReservationsNeverExceedTheCapacity) {
  MemoryBudget budget(1000);
  std::atomic<uint64_t> peak{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 8; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 2000; ++i) {
        MemoryBudget::Reservation r(&budget);
        for (uint64_t n = 100; n <= 300; n += 100) {
          if (!r.GrowTo(n).ok()) break;
          uint64_t used = budget.in_use(), seen = peak.load();
          while (used > seen && !peak.compare_exchange_weak(seen, used)) {
          }
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_LE(peak.load(), 1000u);
  EXPECT_EQ(budget.in_use(), 0u);
}

}  // namespace
}  // namespace pointmark::server
