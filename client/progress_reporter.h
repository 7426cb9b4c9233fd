// A one-line progress bar on stderr for uploads, server-side stages and
// downloads. It draws only when stderr is a terminal: logs and pipes never see
// carriage returns or escape codes. Thread-safe (the upload thread and the
// response reader both report).
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>

namespace pointmark::client {

class ProgressReporter {
 public:
  // Enabled iff `!quiet`, stderr is a terminal and TERM is not "dumb".
  explicit ProgressReporter(bool quiet);
  ~ProgressReporter();  // clears the line
  ProgressReporter(const ProgressReporter&) = delete;
  ProgressReporter& operator=(const ProgressReporter&) = delete;

  bool enabled() const { return enabled_; }

  // `fraction` in [0, 1] within `stage` (clamped). Redraws at most every
  // 100 ms, and at once when the stage changes.
  void Update(std::string_view stage, double fraction, std::string_view detail = "");
  // Update() for byte transfers: the detail shows "12.0/31.5 MiB".
  void UpdateBytes(std::string_view stage, uint64_t done, uint64_t total);
  // Erases the bar so that normal output starts on a clean line.
  void Clear();

 private:
  void DrawLocked();

  const bool enabled_;
  std::mutex mu_;
  std::string stage_;
  std::string detail_;
  double fraction_ = 0;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace pointmark::client
