// What a service call knows about its caller and its RPC, without gRPC.
//
// The handlers (grpc_services.h) fill it from the ServerContext; unit tests
// build it directly.
#pragma once

#include <chrono>
#include <functional>
#include <string_view>

#include "storage/token_store.h"

namespace pointmark::server {

// A progress event for the client: stage ("parse", "eigen", ...), fraction
// of the stage done in [0, 1], and an optional human-readable message. May be
// called from several core worker threads at once.
using ProgressSink =
    std::function<void(std::string_view stage, double fraction, std::string_view message)>;

struct CallContext {
  // The authenticated caller (its token id goes into audit entries).
  storage::Principal caller;
  // True once the client cancelled or the deadline passed. Default: never.
  std::function<bool()> cancelled;
  // The call's deadline. Default: none.
  std::chrono::system_clock::time_point deadline = std::chrono::system_clock::time_point::max();
  // Default: progress is dropped.
  ProgressSink progress;

  bool Cancelled() const { return cancelled && cancelled(); }
  void Report(std::string_view stage, double fraction, std::string_view message = {}) const {
    if (progress) progress(stage, fraction, message);
  }
};

}  // namespace pointmark::server
