// A bounded fork-join loop for independent units of work (patches, batches).
#pragma once

#include <functional>

#include "base/progress.h"
#include "base/status.h"

namespace pointmark {

// Runs body(i) for i in [0, n) on up to `threads` threads (0 = hardware
// concurrency, capped at n). Stops handing out work after the first error or
// when progress.Cancelled(), and returns the error of the lowest index that
// failed (kCancelled if cancelled). body must be safe to call concurrently for
// distinct i.
Status ParallelFor(size_t n, int threads, const std::function<Status(size_t)>& body,
                   const Progress& progress = {});

// The thread count ParallelFor would use for `threads` and n.
int EffectiveThreads(int threads, size_t n);

}  // namespace pointmark
