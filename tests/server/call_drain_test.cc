#include "server/call_drain.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <optional>
#include <thread>

namespace pointmark::server {
namespace {

using std::chrono::milliseconds;
using std::chrono::steady_clock;

TEST(CallDrainTest, CountsCallsUntilTheirMarksAreDestroyed) {
  CallDrain drain;
  {
    auto a = drain.Enter();
    ASSERT_TRUE(a.ok());
    auto b = drain.Enter();
    ASSERT_TRUE(b.ok());
    EXPECT_EQ(drain.in_flight(), 2);
    CallDrain::Call moved(std::move(*a));  // a moved-from mark counts nothing
    EXPECT_EQ(drain.in_flight(), 2);
  }
  EXPECT_EQ(drain.in_flight(), 0);
  EXPECT_TRUE(drain.WaitForIdle(steady_clock::now()));
}

TEST(CallDrainTest, DrainRefusesNewCallsButLetsRunningOnesFinish) {
  CallDrain drain;
  std::optional<Result<CallDrain::Call>> running(drain.Enter());
  ASSERT_TRUE(running->ok());
  drain.StartDrain();
  Result<CallDrain::Call> late = drain.Enter();
  ASSERT_FALSE(late.ok());
  EXPECT_EQ(late.status().code(), StatusCode::kUnavailable);
  EXPECT_NE(late.status().message().find("shutting down"), std::string::npos);
  EXPECT_EQ(drain.in_flight(), 1);

  // Not idle while the call runs: the wait ends at its deadline.
  EXPECT_FALSE(drain.WaitForIdle(steady_clock::now() + milliseconds(20)));

  std::atomic<bool> finished{false};
  std::thread call([&] {
    std::this_thread::sleep_for(milliseconds(50));
    finished = true;
    running.reset();
  });
  EXPECT_TRUE(drain.WaitForIdle(steady_clock::now() + std::chrono::seconds(30)));
  EXPECT_TRUE(finished.load());
  call.join();
  EXPECT_EQ(drain.in_flight(), 0);
}

}  // namespace
}  // namespace pointmark::server
