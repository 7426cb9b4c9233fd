#!/usr/bin/env bash
# The eigen-step benchmarks (bench/eigen_bench.cc): three processes of 3
# repetitions each (a whole process is sometimes 20 % slower on this VM), the
# fastest of each benchmark plotted to docs/eigen_bench.svg and printed as the
# Markdown tables of docs/performance.md ("Eigen solver"). About 15 minutes.
#   bench/eigen_bench.sh [BUILD_DIR]
# With bench/write_doc.py eigen -- bench/eigen_bench.sh, the tables also
# replace the doc's generated block.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
[ -x "$build/bench/eigen_bench" ] || { echo "eigen_bench.sh: build $build/bench/eigen_bench first" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for run in 1 2 3; do
  "$build/bench/eigen_bench" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
    --benchmark_out="$work/eigen_bench-$run.json" --benchmark_out_format=json >&2
done
python3 bench/eigen_tables.py --merged "$work/eigen_bench.json" "$work"/eigen_bench-?.json
python3 bench/plot_eigen_bench.py "$work/eigen_bench.json" docs/eigen_bench.svg
