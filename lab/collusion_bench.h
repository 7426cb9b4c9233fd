// `pointmark-lab bench collusion`: one model shipped to `copies` recipients
// (one mark per copy, the first copy's bases reused), then colluders who
// average their copies point by point or stitch halves of two copies. Each
// suspect is extracted once and every copy is tested on it (core Detect), its
// p-value corrected for the copies tested, as the server's Trace does.
// Reports, per scenario, how often every colluder is found and how many
// innocent copies are accused, and how detection falls as colluders grow.
#pragma once

#include <ostream>
#include <string>

#include "base/status.h"

namespace pointmark::lab {

struct CollusionBenchOptions {
  std::string model;  // cloud file to mark
  int trials = 200;   // per scenario, each with fresh nonces. Default 200.
  int copies = 10;    // copies per trial, colluders among them. Default 10.
  // The growth table's largest k (k = 2, 3, 4, 6, 8, 12, 16, 24, ...), each
  // among k + 8 copies, averaged and stitched. Default 96.
  int max_colluders = 96;
  // Trials per k and way of the growth table. Default 10.
  int growth_trials = 10;
  double p_threshold = 1e-6;  // on the corrected p-value. Default 1e-6.
  int threads = 0;            // 0 = hardware concurrency
};

// Writes a Markdown section to `out`; progress lines go to `log`.
Status RunCollusionBench(const CollusionBenchOptions& options, std::ostream& out,
                         std::ostream& log);

}  // namespace pointmark::lab
