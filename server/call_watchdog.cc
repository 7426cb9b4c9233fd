#include "server/call_watchdog.h"

#include <spdlog/spdlog.h>

namespace pointmark::server {

CallWatchdog::CallWatchdog(CallWatchdogOptions options)
    : options_(options), thread_([this] { Loop(); }) {}

CallWatchdog::~CallWatchdog() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

CallWatchdog::Watch::Watch(Watch&& other) noexcept : owner_(other.owner_), id_(other.id_) {
  other.owner_ = nullptr;
}

CallWatchdog::Watch& CallWatchdog::Watch::operator=(Watch&& other) noexcept {
  if (this != &other) {
    if (owner_ != nullptr) owner_->Unregister(id_);
    owner_ = other.owner_;
    id_ = other.id_;
    other.owner_ = nullptr;
  }
  return *this;
}

CallWatchdog::Watch::~Watch() {
  if (owner_ != nullptr) owner_->Unregister(id_);
}

void CallWatchdog::Watch::Touch() {
  if (owner_ != nullptr) owner_->Touch(id_, false);
}

void CallWatchdog::Watch::UploadDone() {
  if (owner_ != nullptr) owner_->Touch(id_, true);
}

CallWatchdog::Watch CallWatchdog::Register(grpc::ServerContext* context, std::string rpc) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto now = std::chrono::steady_clock::now();
  const uint64_t id = next_id_++;
  entries_.emplace(id, Entry{context, std::move(rpc), now, now});
  return Watch(this, id);
}

int64_t CallWatchdog::cancelled() const {
  std::lock_guard<std::mutex> lock(mu_);
  return cancelled_;
}

void CallWatchdog::Touch(uint64_t id, bool upload_done) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = entries_.find(id);
  if (it == entries_.end()) return;
  it->second.last = std::chrono::steady_clock::now();
  if (upload_done) it->second.uploading = false;
}

void CallWatchdog::Unregister(uint64_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  entries_.erase(id);  // after this, the context is never touched again
}

void CallWatchdog::Loop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!wake_.wait_for(lock, options_.tick, [this] { return stop_; })) {
    const auto now = std::chrono::steady_clock::now();
    for (auto& [id, e] : entries_) {
      if (e.cancelled) continue;
      const char* why = nullptr;
      if (e.uploading && now - e.last >= options_.upload_idle) {
        why = "upload idle";
      } else if (now - e.start >= options_.max_call) {
        why = "call longer than max_call_seconds";
      }
      if (why == nullptr) continue;
      const double seconds =
          std::chrono::duration<double>(now - (e.uploading ? e.last : e.start)).count();
      // Logged first, so the line is there by the time the client sees CANCELLED.
      spdlog::warn("rpc={} cancelled by the server: {} ({:.1f} s)", e.rpc, why, seconds);
      // Under mu_: Unregister waits, so the context is still alive here.
      e.context->TryCancel();
      e.cancelled = true;
      ++cancelled_;
    }
  }
}

}  // namespace pointmark::server
