// What a fuzz target asserts beyond "no crash": a property of the parser that
// must hold for every input (a round trip, an agreement between two readers).
// A violated property aborts, so libFuzzer and the replay runner report it as
// a crash with the input that caused it.
#pragma once

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "base/status.h"

namespace pointmark::fuzz {

inline Status StatusOf(const Status& status) { return status; }
template <typename T>
Status StatusOf(const Result<T>& result) {
  return result.status();
}

// Error messages reach clients as gRPC statuses: whatever the input, they stay
// short (a quoted token is cut, not echoed whole).
inline constexpr size_t kMaxMessageBytes = 512;
}  // namespace pointmark::fuzz

#define PM_FUZZ_CHECK(condition)                                                                   \
  do {                                                                                             \
    if (!(condition)) {                                                                            \
      std::fprintf(stderr, "%s:%d: fuzz property violated: %s\n", __FILE__, __LINE__, #condition); \
      std::abort();                                                                                \
    }                                                                                              \
  } while (0)

// PM_FUZZ_CHECK for a Status or Result that must be OK; prints its error.
#define PM_FUZZ_CHECK_OK(result)                                                                 \
  do {                                                                                           \
    const auto& pm_fuzz_result = (result);                                                       \
    if (!pm_fuzz_result.ok()) {                                                                  \
      std::fprintf(stderr, "%s:%d: fuzz property violated: %s failed: %s\n", __FILE__, __LINE__, \
                   #result, ::pointmark::fuzz::StatusOf(pm_fuzz_result).ToString().c_str());     \
      std::abort();                                                                              \
    }                                                                                            \
  } while (0)

// PM_FUZZ_CHECK(a == b) for byte strings; prints the sizes and the first
// offset where they differ.
#define PM_FUZZ_CHECK_SAME_BYTES(a, b)                                            \
  do {                                                                            \
    const std::string pm_a(a), pm_b(b);                                           \
    if (pm_a != pm_b) {                                                           \
      size_t at = 0;                                                              \
      while (at < pm_a.size() && at < pm_b.size() && pm_a[at] == pm_b[at]) ++at;  \
      std::fprintf(stderr,                                                        \
                   "%s:%d: fuzz property violated: %s == %s (%zu and %zu bytes, " \
                   "first difference at %zu)\n",                                  \
                   __FILE__, __LINE__, #a, #b, pm_a.size(), pm_b.size(), at);     \
      std::abort();                                                               \
    }                                                                             \
  } while (0)
