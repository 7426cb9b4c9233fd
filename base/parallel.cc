#include "base/parallel.h"

#include "base/cpu_count.h"

#include <algorithm>
#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

namespace pointmark {

int EffectiveThreads(int threads, size_t n) {
  const int t = threads > 0 ? threads : AvailableCpus();
  return static_cast<int>(std::min<size_t>(static_cast<size_t>(t), std::max<size_t>(n, 1)));
}

Status ParallelFor(size_t n, int threads, const std::function<Status(size_t)>& body,
                   const Progress& progress) {
  std::atomic<size_t> next{0};
  std::atomic<bool> stop{false};
  std::mutex mu;
  size_t failed_index = n;
  Status failed;
  auto worker = [&] {
    for (;;) {
      if (stop.load()) return;
      if (progress.Cancelled()) {
        std::lock_guard<std::mutex> lock(mu);
        if (failed.ok()) failed = Cancelled("cancelled by the caller");
        stop = true;
        return;
      }
      const size_t i = next.fetch_add(1);
      if (i >= n) return;
      Status s = body(i);
      if (!s.ok()) {
        std::lock_guard<std::mutex> lock(mu);
        if (i < failed_index || failed.code() == StatusCode::kCancelled) {
          failed_index = i;
          failed = std::move(s);
        }
        stop = true;
      }
    }
  };
  const int t = EffectiveThreads(threads, n);
  std::vector<std::thread> pool;
  for (int k = 1; k < t; ++k) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  return failed;
}

}  // namespace pointmark
