// A task run on its own thread at a fixed delay (the server's periodic blob
// garbage collection).
//
//   PeriodicTask gc(std::chrono::hours(1), [&] { (void)maintenance.CollectGarbageScheduled(); });
//   ...
//   gc.RequestStop();  // e.g. from the signal waiter: no new run starts
//   gc.Stop();         // waits for a run in progress, joins the thread
//
// The first run starts one interval after construction, each later one an
// interval after the previous run ended (a slow run never causes a burst). A
// run in progress is not interrupted; Stop() returns once it has finished, so
// shutdown waits at most for one run. An exception escaping the task is
// logged and the schedule continues.
//
// Thread safety: RequestStop() and Stop() may be called from any thread, and
// more than once. Header-only: the class is small and has one user.
#pragma once

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace pointmark::server {

class PeriodicTask {
 public:
  // The thread starts immediately. An interval below 1 ms is taken as 1 ms.
  PeriodicTask(std::chrono::milliseconds interval, std::function<void()> task)
      : interval_(std::max(interval, std::chrono::milliseconds(1))),
        task_(std::move(task)),
        thread_([this] { Loop(); }) {}
  ~PeriodicTask() { Stop(); }
  PeriodicTask(const PeriodicTask&) = delete;
  PeriodicTask& operator=(const PeriodicTask&) = delete;

  // No run starts after this returns; does not wait for a run in progress.
  void RequestStop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    wake_.notify_all();
  }

  // RequestStop(), then waits for the thread to exit.
  void Stop() {
    RequestStop();
    std::lock_guard<std::mutex> lock(join_mu_);
    if (thread_.joinable()) thread_.join();
  }

  // Runs finished so far.
  int64_t runs() const {
    std::lock_guard<std::mutex> lock(mu_);
    return runs_;
  }

 private:
  void Loop() {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      const auto next = std::chrono::steady_clock::now() + interval_;
      if (wake_.wait_until(lock, next, [this] { return stop_; })) return;
      lock.unlock();
      try {
        task_();
      } catch (const std::exception& e) {
        spdlog::error("periodic task threw: {}", e.what());
      } catch (...) {
        spdlog::error("periodic task threw a non-standard exception");
      }
      lock.lock();
      ++runs_;
    }
  }

  const std::chrono::milliseconds interval_;
  const std::function<void()> task_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  bool stop_ = false;  // guarded by mu_
  int64_t runs_ = 0;   // guarded by mu_
  std::mutex join_mu_;
  std::thread thread_;  // last: starts after the other members are constructed
};

}  // namespace pointmark::server
