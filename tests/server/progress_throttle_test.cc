#include "server/progress_throttle.h"

#include <gtest/gtest.h>

namespace pointmark::server {
namespace {

TEST(ProgressThrottleTest, SendsStageStartsStepsAndEnds) {
  ProgressThrottle throttle(0.1);
  int sent = 0;
  for (int i = 0; i <= 1000; ++i) sent += throttle.ShouldSend("eigen", i / 1000.0, false);
  // The first event, then one per 0.1 advance: 11 or so, never all 1001.
  EXPECT_GE(sent, 10);
  EXPECT_LE(sent, 12);
  EXPECT_TRUE(throttle.ShouldSend("detect", 0, false));  // new stage
  EXPECT_FALSE(throttle.ShouldSend("detect", 0.01, false));
  EXPECT_TRUE(throttle.ShouldSend("detect", 0.01, true));  // has a message
  EXPECT_TRUE(throttle.ShouldSend("detect", 1, false));    // the end
}

}  // namespace
}  // namespace pointmark::server
