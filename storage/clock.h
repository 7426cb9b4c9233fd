// Time source of the escrow: microseconds since the Unix epoch (UTC).
// Injected so tests can fix time; must be thread-safe.
#pragma once

#include <cstdint>
#include <functional>

namespace pointmark::storage {

using Clock = std::function<int64_t()>;

// The system clock (CLOCK_REALTIME).
int64_t SystemNowMicros();

}  // namespace pointmark::storage
