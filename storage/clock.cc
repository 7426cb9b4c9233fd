#include "storage/clock.h"

#include <chrono>

namespace pointmark::storage {

int64_t SystemNowMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace pointmark::storage
