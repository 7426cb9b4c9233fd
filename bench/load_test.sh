#!/usr/bin/env bash
# Load and audit-scale test of pointmark-server (issue 14; docs/load.md):
#   1. CLIENTS concurrent clients for DURATION seconds, mixed Embed / Verify /
#      ListAssets (bench/mixed_load), against a fresh server whose upload
#      budget is small enough to be reached: per call kind the status codes
#      and p50/p99/max latency; the server's RSS against its budget.
#   2. The same escrow with AUDIT_ENTRIES more audit entries (bench/audit_fill,
#      a genuine chain): `pointmark audit verify` timed alone, then EMBEDS
#      small Embeds one after another with no verify running and again while
#      VerifyAuditLog runs back to back; their p50/p99 and the ratio.
# Prints Markdown and, when the run completes, writes it into DOC between the
# lines <!-- bench:load --> and <!-- /bench:load --> (bench/write_doc.py).
# Starts its own servers on free loopback ports with a temporary data dir and
# removes them on exit, failure or Ctrl-C.
#
#   bench/load_test.sh [BUILD_DIR]
#
# Environment: CLIENTS (50), DURATION (60 s), MIX (20:40:40, Embed:Verify:List
# weights), SEED (1), BUDGET_BYTES (4194304: the upload budget),
# MAX_UPLOAD_BYTES (1048576), AUDIT_ENTRIES (1000000), EMBEDS (20),
# SERVE_FLAGS (extra `serve` flags), DOC (docs/load.md; empty: do not write),
# SECTION (load: the marker name), KEEP_CSV=DIR (keep the per-call CSVs).
# MALLOC_ARENA_MAX, if set, reaches the server (glibc's arena cap; docs/load.md). Needs the targets pointmark-server,
# pointmark, mixed_load and audit_fill of BUILD_DIR (default build).
#
# Exit status: 0 when every call was OK or an admission refusal, the RSS stayed
# within its bound and the audit chain verified; 1 otherwise; 2 on setup errors.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
clients=${CLIENTS:-50}
duration=${DURATION:-60}
mix=${MIX:-20:40:40}
seed=${SEED:-1}
budget=${BUDGET_BYTES:-4194304}
max_upload=${MAX_UPLOAD_BYTES:-1048576}
audit_entries=${AUDIT_ENTRIES:-1000000}
embeds=${EMBEDS:-20}
doc=${DOC-docs/load.md}
section=${SECTION:-load}
server_bin="$build/server/pointmark-server"
client="$build/client/pointmark"
load_bin="$build/bench/mixed_load"
fill_bin="$build/bench/audit_fill"
for exe in "$server_bin" "$client" "$load_bin" "$fill_bin"; do
  [ -x "$exe" ] || { echo "load_test.sh: missing $exe (build it first)" >&2; exit 2; }
done
medium=tests/fixtures/bunny.ply

work=$(mktemp -d)
server_pid=""
loop_pid=""
cleanup() {
  [ -n "$loop_pid" ] && kill "$loop_pid" 2>/dev/null
  if [ -n "$server_pid" ]; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
  return 0
}
trap cleanup EXIT
trap 'exit 130' INT TERM

load() { uptime | sed 's/.*load average: //'; }
serve_flags=(--upload-budget-bytes "$budget" --max-upload-bytes "$max_upload"
  --max-call-seconds 300 --shutdown-grace-seconds 5)

# shellcheck source=bench/bench_server.sh
source bench/bench_server.sh
# p50 and p99 (nearest rank) of the OK latencies in a mixed_load CSV.
quantiles() {
  python3 - "$1" <<'EOF'
import csv, math, sys
v = sorted(float(r["latency_ms"]) for r in csv.DictReader(open(sys.argv[1])) if r["code"] == "OK")
q = lambda p: v[max(1, math.ceil(p * len(v))) - 1] if v else float("nan")
print(f"{q(0.5):.0f} {q(0.99):.0f} {len(v)}")
EOF
}

report="$work/report.md"
exec 3>&1
exec > >(tee "$report" >&3)
tee_pid=$!
failed=0

"$server_bin" init --data-dir "$work/escrow" --log-level warn | tail -n 1 >"$work/admin.token"
POINTMARK_TOKEN=$(cat "$work/admin.token")
export POINTMARK_TOKEN
start_server load
echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average at start: $(load); data dir on $(df -P "$work" | awk 'NR==2 {print $1}')."
echo
echo "Server: \`${MALLOC_ARENA_MAX:+MALLOC_ARENA_MAX=$MALLOC_ARENA_MAX }pointmark-server serve ${serve_flags[*]}${SERVE_FLAGS:+ $SERVE_FLAGS}\`, workers=$workers, core threads = cores, max_streams = 32 (defaults; its log)."
echo

# ---- 1. Mixed load.
echo "### Mixed load ($clients clients, $duration s)"
echo
"$load_bin" --server "$POINTMARK_SERVER" --medium "$medium" --clients "$clients" \
  --duration "$duration" --mix "$mix" --seed "$seed" --server-pid "$server_pid" \
  --upload-budget "$budget" --workers "$workers" --csv "$work/load.csv" || failed=1
log="$work/server-load.log"
echo
echo "Server log: $(grep -c ' rpc=' "$log") calls logged; by status: $(grep -o ' rpc=[A-Za-z]* caller=[^ ]* status=[A-Z_]*' "$log" | sed 's/ rpc=\([A-Za-z]*\) caller=[^ ]* status=/\1 /' | sort | uniq -c | awk '{printf "%s%s %s %d", sep, $2, $3, $1; sep=", "}'); load average after: $(load)."
echo
stop_server

# ---- 2. VerifyAuditLog over a large log, and Embed beside it.
before=$(python3 -c 'import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute("SELECT COUNT(*) FROM audit_log").fetchone()[0])' "$work/escrow/escrow.db")
echo "### VerifyAuditLog with $audit_entries more audit entries ($before before)"
echo
fill=$("$fill_bin" --data-dir "$work/escrow" --entries "$audit_entries" --verify) || { echo "$fill"; failed=1; }
echo "\`audit_fill\`: $(echo "$fill" | head -n 1); $(echo "$fill" | tail -n 1) (Escrow::VerifyAuditLog, no gRPC)."
echo
start_server audit
log="$work/server-audit.log"
# VerifyAuditLog alone, through the real client (3 runs).
: >"$work/verify.t"
for _ in 1 2 3; do
  /usr/bin/time -f "%e" -o "$work/t" "$client" audit verify >"$work/verify.out" || failed=1
  cat "$work/t" >>"$work/verify.t"
done
entries=$(sed -n 's/audit log ok: \([0-9]*\) entries.*/\1/p' "$work/verify.out")
[ -n "$entries" ] || { echo "**audit verify failed: $(cat "$work/verify.out")**"; failed=1; }
alone_ms=$(grep 'rpc=VerifyAuditLog ' "$log" | sed 's/.*duration_ms=\([0-9.]*\).*/\1/' | paste -sd' ')

# Embeds with nothing else running, then while VerifyAuditLog runs back to back.
embed_run() {
  "$load_bin" --server "$POINTMARK_SERVER" --clouds small --mix 100:0:0 --clients 1 \
    --calls "$embeds" --duration 3600 --seed "$seed" --id-prefix "$1" --csv "$work/$1.csv" \
    >"$work/$1.out" || { cat "$work/$1.out"; failed=1; }
}
embed_run quiet
( while [ ! -e "$work/stop" ]; do
    /usr/bin/time -f "%e" -o "$work/t" "$client" audit verify >"$work/loop.out" 2>&1 &&
      cat "$work/t" >>"$work/loop.t"
  done ) &
loop_pid=$!
sleep 1  # the first verify is under way
embed_run busy
touch "$work/stop"
wait "$loop_pid" || true
loop_pid=""
read -r q50 q99 qn < <(quantiles "$work/quiet.csv")
read -r b50 b99 bn < <(quantiles "$work/busy.csv")
loop_runs=$(wc -l <"$work/loop.t" 2>/dev/null || echo 0)
echo "| what | runs | wall s (client, each run) | server duration_ms |"
echo "|---|---|---|---|"
echo "| \`pointmark audit verify\`, nothing else running | 3 | $(paste -sd' ' "$work/verify.t") | $alone_ms |"
echo "| the same, back to back during the busy embeds | $loop_runs | $(paste -sd' ' "$work/loop.t" 2>/dev/null) | |"
echo
echo "Result: $(cat "$work/verify.out")"
echo
echo "| Embed of the small cloud, one client, $embeds calls | OK | p50 ms | p99 ms |"
echo "|---|---|---|---|"
echo "| nothing else running | $qn | $q50 | $q99 |"
echo "| while VerifyAuditLog runs | $bn | $b50 | $b99 |"
echo "| ratio (while / alone) | | $(awk -v a="$b50" -v b="$q50" 'BEGIN {printf "%.2f", a / b}') | $(awk -v a="$b99" -v b="$q99" 'BEGIN {printf "%.2f", a / b}') |"
echo
echo "Load average at the end: $(load)."
stop_server
if [ -n "${KEEP_CSV:-}" ]; then cp "$work"/*.csv "$KEEP_CSV"/; fi

exec >&3 3>&-
wait "$tee_pid" 2>/dev/null || true
# write_doc.py echoes what it writes: already shown above.
if [ -n "$doc" ]; then python3 bench/write_doc.py "$section" --doc "$doc" -- cat "$report" >/dev/null; fi
exit "$failed"
