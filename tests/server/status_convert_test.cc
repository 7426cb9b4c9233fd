#include "server/status_convert.h"

#include <gtest/gtest.h>

#include <map>

namespace pointmark::server {
namespace {

// gRPC's own names for its codes (grpc/status.h), the oracle for the table.
const std::map<grpc::StatusCode, std::string_view>& GrpcNames() {
  static const std::map<grpc::StatusCode, std::string_view> names = {
      {grpc::StatusCode::OK, "OK"},
      {grpc::StatusCode::CANCELLED, "CANCELLED"},
      {grpc::StatusCode::INVALID_ARGUMENT, "INVALID_ARGUMENT"},
      {grpc::StatusCode::DEADLINE_EXCEEDED, "DEADLINE_EXCEEDED"},
      {grpc::StatusCode::NOT_FOUND, "NOT_FOUND"},
      {grpc::StatusCode::ALREADY_EXISTS, "ALREADY_EXISTS"},
      {grpc::StatusCode::PERMISSION_DENIED, "PERMISSION_DENIED"},
      {grpc::StatusCode::RESOURCE_EXHAUSTED, "RESOURCE_EXHAUSTED"},
      {grpc::StatusCode::FAILED_PRECONDITION, "FAILED_PRECONDITION"},
      {grpc::StatusCode::UNAUTHENTICATED, "UNAUTHENTICATED"},
      {grpc::StatusCode::DATA_LOSS, "DATA_LOSS"},
      {grpc::StatusCode::INTERNAL, "INTERNAL"},
      {grpc::StatusCode::UNAVAILABLE, "UNAVAILABLE"},
  };
  return names;
}

TEST(StatusConvertTest, EveryCodeMapsToTheGrpcCodeOfTheSameName) {
  for (int i = 0; i <= static_cast<int>(StatusCode::kUnavailable); ++i) {
    auto code = static_cast<StatusCode>(i);
    grpc::StatusCode mapped = ToGrpcCode(code);
    EXPECT_NE(mapped, grpc::StatusCode::UNKNOWN) << StatusCodeName(code);
    auto it = GrpcNames().find(mapped);
    ASSERT_NE(it, GrpcNames().end()) << StatusCodeName(code);
    EXPECT_EQ(it->second, StatusCodeName(code));
  }
}

TEST(StatusConvertTest, KeepsShortMessagesAndOk) {
  EXPECT_TRUE(ToGrpcStatus(Status::Ok()).ok());
  grpc::Status s = ToGrpcStatus(InvalidArgument("line 3: expected 3 values"));
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(s.error_message(), "line 3: expected 3 values");
}

TEST(StatusConvertTest, BoundsLongMessagesWithoutSplittingUtf8) {
  // "é" is two bytes; a cut at an odd offset would split one.
  std::string message;
  for (int i = 0; i < 2000; ++i) message += "\xc3\xa9";
  grpc::Status s = ToGrpcStatus(DataLoss(message));
  ASSERT_LE(s.error_message().size(), kMaxStatusMessageBytes);
  EXPECT_EQ(s.error_message().substr(s.error_message().size() - 3), "...");
  std::string body = s.error_message().substr(0, s.error_message().size() - 3);
  ASSERT_EQ(body.size() % 2, 0u);
  for (size_t i = 0; i < body.size(); i += 2) {
    EXPECT_EQ(body.substr(i, 2), "\xc3\xa9") << "at byte " << i;
  }
  for (size_t max : {0, 1, 2, 3, 4, 5, 10}) {
    EXPECT_LE(BoundMessage(message, max).size(), std::max<size_t>(max, 3));
  }
}

}  // namespace
}  // namespace pointmark::server
