#!/usr/bin/env bash
# The time to make a claim report (issue 13; docs/evidence.md, "Cost"),
# through a real pointmark-server: MODEL is embedded, its marked copy
# verified (the claim, signed, with its pictures), then, medians of RUNS:
#   claims get     the claim by id (the baseline: the same round trip, no page)
#   claims report  the signed page rendered from the stored payload
#   claims check   the offline check (signature and re-render), no server
# Prints Markdown and, when the run completes, writes it into DOC between
# <!-- bench:report --> and <!-- /bench:report --> (bench/write_doc.py).
#
#   bench/report_bench.sh [BUILD_DIR]
#
# Environment: MODEL (../shared/data/rs1_scene.ply, else tests/fixtures/bunny.ply),
# RUNS (5), DOC (docs/evidence.md; empty: do not write).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
model=${MODEL:-../shared/data/rs1_scene.ply}
[ -f "$model" ] || model=tests/fixtures/bunny.ply
runs=${RUNS:-5}
doc=${DOC-docs/evidence.md}
server_bin="$build/server/pointmark-server"
client="$build/client/pointmark"
for exe in "$server_bin" "$client"; do
  [ -x "$exe" ] || { echo "report_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done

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

now() { date +%s.%N; }
median() { sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }
# time_calls N CMD...: median wall seconds of N runs (each must exit 0).
time_calls() {
  local n=$1
  shift
  for _ in $(seq 1 "$n"); do
    local t0 t1
    t0=$(now)
    "$@" >/dev/null
    t1=$(now)
    echo "$t1 - $t0" | bc -l
  done | median
}

report="$work/report.md"
exec 3>&1
exec > >(tee "$report" >&3)

"$server_bin" init --data-dir "$work/escrow" --log-level warn | tail -n 1 >"$work/admin.token"
POINTMARK_TOKEN=$(cat "$work/admin.token")
export POINTMARK_TOKEN
start_server report
embed_s=$(time_calls 1 "$client" --json embed "$model" --out "$work/marked.ply")
asset=$("$client" --json assets list | python3 -c 'import json,sys; print(json.load(sys.stdin)["assets"][0]["asset_id"])')
t0=$(now)
"$client" --json verify "$work/marked.ply" --asset "$asset" >"$work/verify.json"
verify_s=$(echo "$(now) - $t0" | bc -l)
claim=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["claim_id"])' "$work/verify.json")
points=$(python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print(r.get("suspect_points", r.get("points", "?")))' "$work/verify.json")
"$client" keys evidence-public-key --out "$work/pub.pem" 2>/dev/null
get_s=$(time_calls "$runs" "$client" --json claims get "$claim")
report_s=$(time_calls "$runs" "$client" claims report "$claim" --out "$work/claim.html")
check_s=$(time_calls "$runs" "$client" claims check "$work/claim.html" --public-key "$work/pub.pem")
stop_server

echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average $(uptime | sed 's/.*load average: //');"
echo "model $(basename "$model") ($(stat -c %s "$model") bytes), default parameters; the suspect is the marked copy."
echo
echo "| step | wall s | / claims get |"
echo "|---|---|---|"
printf '| embed (once) | %.2f | |\n' "$embed_s"
printf '| verify: the signed claim with its pictures (once) | %.2f | |\n' "$verify_s"
printf '| claims get (median of %d) | %.3f | 1 |\n' "$runs" "$get_s"
printf '| claims report (median of %d) | %.3f | %.2f |\n' "$runs" "$report_s" "$(echo "$report_s / $get_s" | bc -l)"
printf '| claims check, offline (median of %d) | %.3f | %.2f |\n' "$runs" "$check_s" "$(echo "$check_s / $get_s" | bc -l)"
echo
echo "Report file: $(stat -c %s "$work/claim.html") bytes."

exec >&3 3>&-
sleep 0.2
if [ -n "$doc" ]; then
  python3 bench/write_doc.py report --doc "$doc" -- cat "$report" >/dev/null
fi
