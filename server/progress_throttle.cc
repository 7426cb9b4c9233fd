#include "server/progress_throttle.h"

namespace pointmark::server {

bool ProgressThrottle::ShouldSend(std::string_view stage, double fraction, bool has_message) {
  std::lock_guard lock(mu_);
  bool send =
      has_message || stage != stage_ || fraction - last_ >= step_ || (fraction >= 1 && last_ < 1);
  if (!send) return false;
  if (stage != stage_) {
    stage_ = std::string(stage);
    last_ = fraction;
  } else if (fraction > last_) {
    last_ = fraction;
  }
  return true;
}

}  // namespace pointmark::server
