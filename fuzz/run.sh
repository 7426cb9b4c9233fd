#!/usr/bin/env bash
# A fuzzing campaign: builds the libFuzzer targets with clang (ASan + UBSan)
# in build-fuzz/, runs each from its committed corpus, merges what it found
# back into fuzz/corpus/NAME (minimized by coverage), and appends one line per
# target to fuzz/campaign.log. Crashes go to fuzz/crashes/NAME/; fix them, then
# commit the input as fuzz/corpus/NAME/regression-WHAT so CI replays it.
#
#   fuzz/run.sh [SECONDS_PER_TARGET] [TARGET...]     (default 600 s, every target)
#
# Targets: ply pcd xyz record correspondences bearer. Needs clang and
# libclang-rt-14-dev (Debian); CI only replays the corpora (Fuzz.Replay.*).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-600}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(ply pcd xyz record correspondences bearer)

declare -A max_len=([ply]=16384 [pcd]=16384 [xyz]=8192 [record]=70000 [correspondences]=4096
                    [bearer]=512)

# FUZZ_NO_BUILD=1 skips the build, so two campaigns can share build-fuzz/.
# FUZZ_TIMEOUT (default 20 s) is libFuzzer's per-input limit, in wall time: a
# campaign run at low priority beside other work needs more, or starved
# inputs are reported as timeouts (replay them alone to tell).
if [ -z "${FUZZ_NO_BUILD:-}" ]; then
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DPOINTMARK_FUZZ=ON -DPOINTMARK_BUILD_TESTS=OFF -DPOINTMARK_BUILD_BENCH=OFF >/dev/null
  cmake --build build-fuzz -j "$(nproc)" --target "${targets[@]/%/_fuzzer}"
fi

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
for t in "${targets[@]}"; do
  corpus=fuzz/corpus/$t
  work=$(mktemp -d)
  merged=$(mktemp -d)
  mkdir -p "fuzz/crashes/$t"
  log=$(mktemp)
  start=$(date +%s)
  # -rss_limit_mb and -malloc_limit_mb turn a reader that allocates without
  # bound into a reported crash instead of a slow run.
  # -max_total_time is wall time; the CPU time (user + system) is logged too,
  # since a campaign sharing the machine gets less than its wall time.
  cpu_file=$(mktemp)
  set +e
  TIMEFORMAT='%U %S'
  { time "build-fuzz/fuzz/${t}_fuzzer" -max_total_time="$seconds" -max_len="${max_len[$t]}" \
      -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout="${FUZZ_TIMEOUT:-20}" -print_final_stats=1 \
      -artifact_prefix="fuzz/crashes/$t/" "$work" "$corpus" 2>"$log"; } 2>"$cpu_file"
  rc=$?
  set -e
  elapsed=$(( $(date +%s) - start ))
  cpu=$(awk '{printf "%d", $1 + $2}' "$cpu_file")
  rm -f "$cpu_file"
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  # Keep the hand-made seeds and regressions by name; the rest is re-minimized.
  "build-fuzz/fuzz/${t}_fuzzer" -merge=1 -max_len="${max_len[$t]}" "$merged" "$corpus" "$work" \
    2>/dev/null >/dev/null
  find "$corpus" -type f ! -name 'seed-*' ! -name 'regression-*' -delete
  # libFuzzer names its files by SHA-1; skip copies of the named ones.
  named=$(find "$corpus" -type f -exec sha1sum {} + | cut -d' ' -f1)
  for f in "$merged"/*; do
    [ -f "$f" ] || continue
    grep -qx "$(basename "$f")" <<<"$named" || cp "$f" "$corpus/"
  done
  crashes=$(find "fuzz/crashes/$t" -type f | wc -l)
  files=$(find "$corpus" -type f | wc -l)
  printf '%s target=%s seconds=%s cpu=%s runs=%s cov=%s corpus=%s crashes=%s exit=%s\n' \
    "$(date -u +%Y-%m-%dT%H:%M:%SZ)" "$t" "$elapsed" "$cpu" "${runs:-?}" "${cov:-?}" "$files" \
    "$crashes" "$rc" | tee -a fuzz/campaign.log
  [ "$rc" -eq 0 ] || tail -40 "$log"
  rm -rf "$work" "$merged" "$log"
done
