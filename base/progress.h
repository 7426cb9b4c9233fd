// Progress reporting and cooperative cancellation for long core operations.
//
// Thread safety: a Progress may be called from several worker threads at
// once; the callbacks the caller supplies must tolerate that.
#pragma once

#include <functional>
#include <string_view>

namespace pointmark {

struct Progress {
  // Called with a stage name ("patching", "eigen", "mls", ...) and the
  // fraction of that stage done, in [0, 1]. Default: nothing.
  std::function<void(std::string_view stage, double fraction)> report;
  // Polled between units of work (patches, batches of points); returning true
  // makes the operation stop and return StatusCode::kCancelled. Default: never.
  std::function<bool()> cancelled;

  void Report(std::string_view stage, double fraction) const {
    if (report) report(stage, fraction);
  }
  bool Cancelled() const { return cancelled && cancelled(); }
};

}  // namespace pointmark
