// Ctrl-C during a streaming call: cancel the RPC instead of dying, so that the
// temporary output file is removed and the server stops working on the call.
#pragma once

#include <atomic>
#include <thread>

#include <grpcpp/client_context.h>

namespace pointmark::client {

// While alive, SIGINT and SIGTERM cancel `context` (via TryCancel) instead of
// terminating the process; the previous handlers are restored on destruction.
// One instance at a time.
class CancelOnInterrupt {
 public:
  explicit CancelOnInterrupt(grpc::ClientContext* context);
  ~CancelOnInterrupt();
  CancelOnInterrupt(const CancelOnInterrupt&) = delete;
  CancelOnInterrupt& operator=(const CancelOnInterrupt&) = delete;

  // True once a signal arrived.
  bool interrupted() const;

 private:
  std::atomic<bool> stop_{false};
  std::thread watcher_;
};

}  // namespace pointmark::client
