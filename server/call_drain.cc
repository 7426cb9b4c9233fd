#include "server/call_drain.h"

namespace pointmark::server {

CallDrain::Call::~Call() {
  if (owner_ != nullptr) owner_->Leave();
}

Result<CallDrain::Call> CallDrain::Enter() {
  std::lock_guard lock(mu_);
  if (draining_) return Unavailable("the server is shutting down; retry on another instance");
  ++in_flight_;
  return Call(this);
}

void CallDrain::StartDrain() {
  std::lock_guard lock(mu_);
  draining_ = true;
}

bool CallDrain::WaitForIdle(std::chrono::steady_clock::time_point deadline) {
  std::unique_lock lock(mu_);
  return idle_.wait_until(lock, deadline, [this] { return in_flight_ == 0; });
}

int CallDrain::in_flight() const {
  std::lock_guard lock(mu_);
  return in_flight_;
}

void CallDrain::Leave() {
  std::lock_guard lock(mu_);
  if (--in_flight_ == 0) idle_.notify_all();
}

}  // namespace pointmark::server
