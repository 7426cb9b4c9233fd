// `pointmark-lab bench robustness`: regenerates docs/robustness.md's tables
// on one model: the paper's attacks with the paper's parameter sets, the
// soundness checks, re-embedding repeated over independent attacker key sets,
// and the strongest level of each attack family that still decides "present".
#pragma once

#include <ostream>
#include <string>

#include "base/status.h"

namespace pointmark::lab {

struct RobustnessBenchOptions {
  std::string model;        // cloud file to mark and attack
  std::string color_model;  // optional: a colored cloud for the color section
  int wrong_keys = 20;      // wrong-key trials for soundness. Default 20.
  // Re-embedding trials, each with its own attacker keys; 0 skips that
  // section. Each trial embeds 10 further marks per attacker group (four
  // groups), so its cost is about 40 embeds. Default 10.
  int reembed_trials = 10;
  // Trials of the patch-size section: 10 equal-strength re-embeddings against
  // owner patches of 1, 4 and 8 times the minimum size u*c*w; 0 skips it.
  // Each trial embeds 30 further marks, 10 of them with the largest patches
  // (about 5 s each on the bunny), so it is the slowest section. Default 5.
  int patch_trials = 5;
  uint64_t seed = 1;   // seeds every attack. Default 1.
  bool sweeps = true;  // also find the strongest surviving level per family
  int threads = 0;     // 0 = hardware concurrency
  // Verify with the paper's resampling (VerifyOptions::reference_resampling
  // false), to compare the two. Default false.
  bool paper_resampling = false;
};

// Writes a Markdown section to `out`; progress lines go to `log`.
Status RunRobustnessBench(const RobustnessBenchOptions& options, std::ostream& out,
                          std::ostream& log);

}  // namespace pointmark::lab
