#include "base/status.h"

#include <gtest/gtest.h>

namespace pointmark {
namespace {

Result<int> ParsePositive(int v) {
  if (v <= 0) return InvalidArgument("value " + std::to_string(v) + " must be positive");
  return v;
}

Result<int> Doubled(int v) {
  PM_ASSIGN_OR_RETURN(int x, ParsePositive(v));
  return 2 * x;
}

TEST(StatusTest, ErrorPropagatesWithCodeAndMessage) {
  auto r = Doubled(-3);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(r.status().ToString(), "INVALID_ARGUMENT: value -3 must be positive");
  EXPECT_EQ(*Doubled(4), 8);
}

TEST(StatusTest, WithContextPrefixesOnlyErrors) {
  EXPECT_TRUE(Status::Ok().WithContext("ctx").ok());
  EXPECT_EQ(NotFound("asset 7").WithContext("verify").message(), "verify: asset 7");
}

}  // namespace
}  // namespace pointmark
