#include "base/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <vector>

namespace pointmark {
namespace {

TEST(ParallelForTest, RunsEveryIndexOnce) {
  std::vector<std::atomic<int>> hits(1000);
  ASSERT_TRUE(ParallelFor(hits.size(), 4, [&](size_t i) {
                hits[i]++;
                return Status::Ok();
              }).ok());
  for (auto& h : hits) EXPECT_EQ(h.load(), 1);
}

TEST(ParallelForTest, ReturnsTheLowestFailingIndex) {
  Status s = ParallelFor(100, 1, [](size_t i) {
    return i >= 40 ? InvalidArgument("unit " + std::to_string(i)) : Status::Ok();
  });
  EXPECT_EQ(s.message(), "unit 40");
}

TEST(ParallelForTest, StopsWhenCancelled) {
  std::atomic<int> ran{0};
  Progress progress;
  progress.cancelled = [&] { return ran.load() >= 5; };
  Status s = ParallelFor(
      1000, 2,
      [&](size_t) {
        ran++;
        return Status::Ok();
      },
      progress);
  EXPECT_EQ(s.code(), StatusCode::kCancelled);
  EXPECT_LT(ran.load(), 1000);
}

}  // namespace
}  // namespace pointmark
