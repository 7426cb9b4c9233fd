// The one conversion from pointmark::Status to grpc::Status.
//
// Every handler returns through ToGrpcStatus, so the mapping is a table and
// the message length is bounded in one place. Our codes mirror gRPC's, so the
// table is one to one; nothing maps to UNKNOWN.
#pragma once

#include <grpcpp/support/status.h>

#include <cstddef>

#include "base/status.h"

namespace pointmark::server {

// Longest status message sent to a client (bytes); longer ones are cut at a
// UTF-8 boundary and end in "...". Keeps a huge parser message or an echoed
// input out of the trailers (whose size gRPC also limits).
inline constexpr size_t kMaxStatusMessageBytes = 1024;

grpc::StatusCode ToGrpcCode(StatusCode code);
grpc::Status ToGrpcStatus(const Status& status);

// Cuts `message` to at most `max_bytes` bytes without splitting a UTF-8
// sequence, appending "..." when it cut.
std::string BoundMessage(std::string_view message, size_t max_bytes = kMaxStatusMessageBytes);

}  // namespace pointmark::server
