#include "server/work_limiter.h"

#include <algorithm>
#include <string>
#include <utility>

namespace pointmark::server {

WorkLimiter::WorkLimiter(int slots, std::function<void()> after_release)
    : slots_(std::max(1, slots)), after_release_(std::move(after_release)) {}

WorkLimiter::Slot& WorkLimiter::Slot::operator=(Slot&& other) noexcept {
  if (this != &other) {
    Release();
    owner_ = other.owner_;
    other.owner_ = nullptr;
  }
  return *this;
}

void WorkLimiter::Slot::Release() {
  WorkLimiter* owner = owner_;
  owner_ = nullptr;
  if (owner == nullptr) return;
  owner->ReleaseOne();
  if (owner->after_release_) owner->after_release_();
}

Result<WorkLimiter::Slot> WorkLimiter::Acquire(const std::function<bool()>& cancelled,
                                               std::chrono::system_clock::time_point deadline,
                                               std::chrono::milliseconds poll) {
  std::unique_lock lock(mu_);
  const uint64_t ticket = next_ticket_++;
  queue_.push_back(ticket);
  Status failure;
  while (true) {
    if (closed_) {
      failure = Unavailable("server is shutting down");
      break;
    }
    if (in_use_ < slots_ && queue_.front() == ticket) break;
    if (cancelled && cancelled()) {
      failure = Cancelled("cancelled while waiting for a worker");
      break;
    }
    auto now = std::chrono::system_clock::now();
    if (now >= deadline) {
      failure = Status(StatusCode::kDeadlineExceeded, "deadline passed while waiting for one of " +
                                                          std::to_string(slots_) + " workers");
      break;
    }
    auto wake = deadline - now < poll ? deadline : now + poll;
    cv_.wait_until(lock, wake);
  }
  queue_.erase(std::find(queue_.begin(), queue_.end(), ticket));
  if (failure.ok()) ++in_use_;
  // The next in line may now be at the front (and a slot may still be free):
  // wake everyone, since a condition variable cannot wake one chosen thread.
  lock.unlock();
  cv_.notify_all();
  if (!failure.ok()) return failure;
  return Slot(this);
}

Result<WorkLimiter::Slot> WorkLimiter::TryAcquire() {
  std::lock_guard lock(mu_);
  if (closed_) return Unavailable("server is shutting down");
  if (in_use_ >= slots_ || !queue_.empty()) {
    return ResourceExhausted("server busy: all " + std::to_string(slots_) +
                             " slots are in use, retry later");
  }
  ++in_use_;
  return Slot(this);
}

void WorkLimiter::ReleaseOne() {
  {
    std::lock_guard lock(mu_);
    --in_use_;
  }
  cv_.notify_all();
}

void WorkLimiter::Close() {
  {
    std::lock_guard lock(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

int WorkLimiter::in_use() const {
  std::lock_guard lock(mu_);
  return in_use_;
}

int WorkLimiter::waiting() const {
  std::lock_guard lock(mu_);
  return static_cast<int>(queue_.size());
}

}  // namespace pointmark::server
