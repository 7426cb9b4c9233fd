// Counts the RPCs in flight so that shutdown can wait for them before it
// closes any connection.
//
// Why not just grpc::Server::Shutdown(deadline)? It sends GOAWAY at once, and
// the HTTP/2 transport then closes each connection the moment its last stream
// has written its trailers. A sanitizer run of the graceful-shutdown test saw
// an Embed that had finished on the server fail on the client with "recvmsg:
// Connection reset by peer". Our reading (not observed directly): the close
// met unread client acknowledgements, became a TCP reset, and lost what was
// still in the send buffer. Draining first, while the connections stay open,
// lets every finished call reach its client; Shutdown then closes idle ones.
//
// Thread safety: all methods may be called from any thread.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

#include "base/status.h"

namespace pointmark::server {

class CallDrain {
 public:
  CallDrain() = default;
  CallDrain(const CallDrain&) = delete;
  CallDrain& operator=(const CallDrain&) = delete;

  // RAII mark of one call in flight, from Enter().
  class Call {
   public:
    Call(Call&& other) noexcept : owner_(other.owner_) { other.owner_ = nullptr; }
    Call& operator=(Call&&) = delete;
    Call(const Call&) = delete;
    Call& operator=(const Call&) = delete;
    ~Call();

   private:
    friend class CallDrain;
    explicit Call(CallDrain* owner) : owner_(owner) {}
    CallDrain* owner_ = nullptr;
  };

  // A mark for a new call, or kUnavailable once StartDrain() was called.
  Result<Call> Enter();

  // From now on Enter() refuses; calls already in flight go on.
  void StartDrain();

  // Blocks until no call is in flight (true) or `deadline` passes (false).
  bool WaitForIdle(std::chrono::steady_clock::time_point deadline);

  int in_flight() const;

 private:
  void Leave();
  mutable std::mutex mu_;
  std::condition_variable idle_;
  int in_flight_ = 0;
  bool draining_ = false;
};

}  // namespace pointmark::server
