#!/usr/bin/env bash
# One mark per copy, measured through a real pointmark-server (issue 12;
# docs/performance.md, "Copies and trace"):
#   1. COPIES Embeds of MODEL, one per recipient: each call's wall time (the
#      client's, upload to marked file written) and the bytes it added to the
#      escrow (blob files + database), the later ones against the first.
#   2. Trace: `pointmark verify` and `pointmark trace` of one copy (the second
#      recipient's) with COPIES copies, then again with TRACE_COPIES copies
#      (bench/copies_fill adds the rest, each with a fresh nonce); medians of
#      RUNS each, and the trace's time beyond the verify's. Every trace must
#      name the leaker's copy alone: innocent copies accused are counted.
# Prints Markdown and, when the run completes, writes it into DOC between
# <!-- bench:copies --> and <!-- /bench:copies --> (bench/write_doc.py).
#
#   bench/copies_bench.sh [BUILD_DIR]
#
# Environment: MODEL (tests/fixtures/bunny.ply), COPIES (6), TRACE_COPIES
# (10000), RUNS (3), DOC (docs/performance.md; empty: do not write).
# Exit status: 0 when every trace found the leaker alone, 1 otherwise, 2 on setup errors.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
model=${MODEL:-tests/fixtures/bunny.ply}
copies=${COPIES:-6}
trace_copies=${TRACE_COPIES:-10000}
runs=${RUNS:-3}
doc=${DOC-docs/performance.md}
server_bin="$build/server/pointmark-server"
client="$build/client/pointmark"
fill_bin="$build/bench/copies_fill"
for exe in "$server_bin" "$client" "$fill_bin"; do
  [ -x "$exe" ] || { echo "copies_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done
[ "$copies" -ge 2 ] || { echo "COPIES must be at least 2" >&2; exit 2; }

work=$(mktemp -d)
server_pid=""
cleanup() {
  [ -n "$server_pid" ] && { kill -TERM "$server_pid" 2>/dev/null; wait "$server_pid" 2>/dev/null; }
  rm -rf "$work"
  return 0
}
trap cleanup EXIT
trap 'exit 130' INT TERM
serve_flags=(--shutdown-grace-seconds 5)
# shellcheck source=bench/bench_server.sh
source bench/bench_server.sh

escrow_bytes() { du -sb "$work/escrow" | cut -f1; }
now() { date +%s.%N; }
median() { sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }

report="$work/report.md"
exec 3>&1
exec > >(tee "$report" >&3)
failed=0

"$server_bin" init --data-dir "$work/escrow" --log-level warn | tail -n 1 >"$work/admin.token"
POINTMARK_TOKEN=$(cat "$work/admin.token")
export POINTMARK_TOKEN
start_server embed
points=$(python3 -c 'import sys; h=open(sys.argv[1],"rb").read(4096).split(b"end_header")[0]; print([l.split()[2] for l in h.split(b"\n") if l.startswith(b"element vertex")][0].decode())' "$model")
echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average $(uptime | sed 's/.*load average: //'); model $(basename "$model") ($points points, $(stat -c %s "$model") bytes), default parameters."
echo
echo "### Copies: $copies Embeds of one model, one per recipient"
echo
echo "| copy | recipient | wall s | / first | escrow bytes added | / first | bases reused from |"
echo "|---|---|---|---|---|---|---|"
first_s="" first_bytes="" ids=()
for i in $(seq 0 $((copies - 1))); do
  before=$(escrow_bytes)
  t0=$(now)
  out=$("$client" --json embed "$model" --out "$work/copy-$i.ply" --recipient "recipient-$i")
  t1=$(now)
  added=$(( $(escrow_bytes) - before ))
  wall=$(echo "$t1 - $t0" | bc -l)
  id=$(python3 -c 'import json,sys; print(json.load(sys.stdin)["asset_id"])' <<<"$out")
  ids+=("$id")
  if [ -z "$first_s" ]; then first_s=$wall; first_bytes=$added; fi
  source_copy=$(python3 -c 'import json,sys; print(json.load(sys.stdin).get("source_copy_id","") or "-")' <<<"$out")
  printf '| %d | recipient-%d | %.2f | %.3f | %d | %.4f | %s |\n' "$((i + 1))" "$i" "$wall" \
    "$(echo "$wall / $first_s" | bc -l)" "$added" "$(echo "$added / $first_bytes" | bc -l)" "$source_copy"
done
cmp -s "$work/copy-0.ply" "$work/copy-1.ply" && { echo "copies 1 and 2 are byte-identical"; failed=1; }
echo
leaked="$work/copy-1.ply"
leaker=${ids[1]}

# time_calls N CMD...: median wall seconds of N runs; the last run's stdout in $work/last.json.
time_calls() {
  local n=$1
  shift
  for _ in $(seq 1 "$n"); do
    local t0 t1
    t0=$(now)
    "$@" >"$work/last.json" || true
    t1=$(now)
    echo "$t1 - $t0" | bc -l
  done | median
}
# check_trace: the last trace named the leaker's copy alone; prints "present/tested".
check_trace() {
  python3 - "$work/last.json" "$leaker" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
present = [c for c in r["copies"] if c["decision"] == "present"]
ok = [c["asset_id"] for c in present] == [sys.argv[2]]
print(f'{len(present)} {r["copies_tested"]} {"ok" if ok else "WRONG"} 1e{r["copies"][0]["log10_p_value"]:.0f}')
PY
}
echo "### Trace: the suspect is recipient-1's copy, unchanged"
echo
echo "| copies of the source | verify s (median of $runs) | trace s (median of $runs) | trace - verify s | copies present / tested | leaker alone | leaker's corrected p |"
echo "|---|---|---|---|---|---|---|"
trace_row() {
  local v t
  v=$(time_calls "$runs" "$client" --json verify "$leaked" --asset "$leaker")
  t=$(time_calls "$runs" "$client" --json trace "$leaked" --asset "${ids[0]}")
  read -r present tested verdict p <<<"$(check_trace)"
  [ "$verdict" = ok ] || failed=1
  printf '| %d | %.2f | %.2f | %.2f | %s / %s | %s | %s |\n' "$1" "$v" "$t" \
    "$(echo "$t - $v" | bc -l)" "$present" "$tested" "$verdict" "$p"
}
trace_row "$copies"
stop_server
fill=$("$fill_bin" --data-dir "$work/escrow" --asset "${ids[0]}" --copies $((trace_copies - copies)))
start_server trace
trace_row "$trace_copies"
stop_server
echo
echo "copies_fill: $fill. Load average at the end: $(uptime | sed 's/.*load average: //')."

exec >&3 3>&-
sleep 0.2  # let tee finish the report
if [ "$failed" -eq 0 ] && [ -n "$doc" ]; then
  python3 bench/write_doc.py copies --doc "$doc" -- cat "$report" >/dev/null
fi
exit "$failed"
