#!/usr/bin/env bash
# Sums fuzz/campaign.log per target, as the table in docs/reliability.md:
# CPU time (the logged cpu=, or the wall seconds= of runs from before CPU time
# was logged, which had the machine to themselves), executions, and the last
# run's coverage and corpus size.
#
#   fuzz/summary.sh [LOG]
set -euo pipefail
cd "$(dirname "$0")/.."
awk '
  {
    delete f
    for (i = 2; i <= NF; i++) { split($i, kv, "="); f[kv[1]] = kv[2] }
    t = f["target"]
    if (t == "") next
    if (!(t in cpu)) order[++n] = t
    cpu[t] += ("cpu" in f) ? f["cpu"] : f["seconds"]
    if (f["runs"] ~ /^[0-9]+$/) runs[t] += f["runs"]
    if (f["cov"] ~ /^[0-9]+$/) cov[t] = f["cov"]
    corpus[t] = f["corpus"]
  }
  END {
    print "| target | CPU time | executions | coverage (edges) | corpus |"
    print "| --- | ---: | ---: | ---: | ---: |"
    for (i = 1; i <= n; i++) {
      t = order[i]
      printf "| `%s` | %d s (%.2f h) | %.1f M | %d | %d |\n", t, cpu[t], cpu[t] / 3600, runs[t] / 1e6, cov[t], corpus[t]
    }
  }' "${1:-fuzz/campaign.log}"
