// Decides which progress events are worth a message to the client: the first
// of each stage, each advance of at least `step`, the end of a stage, and any
// event with a message. Core reports per patch or per batch, which would
// otherwise be thousands of messages.
//
// Thread safety: ShouldSend may be called from several threads at once.
#pragma once

#include <mutex>
#include <string>
#include <string_view>

namespace pointmark::server {

class ProgressThrottle {
 public:
  // `step` in (0, 1]: the smallest advance within a stage that is sent. Default 0.05.
  explicit ProgressThrottle(double step = 0.05) : step_(step) {}

  bool ShouldSend(std::string_view stage, double fraction, bool has_message);

 private:
  const double step_;
  std::mutex mu_;
  std::string stage_;
  double last_ = -1;
};

}  // namespace pointmark::server
