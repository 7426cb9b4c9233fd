#!/usr/bin/env bash
# Server benchmarks, printed as Markdown (docs/performance.md, "Server";
# bench/write_doc.py server -- ... puts them there):
#   1. Embed of the bunny through gRPC (real client, whole process) against the
#      lab CLI, the idempotent repeat, and where the server's time goes;
#   2. C concurrent clients verifying the marked bunny: p50/p99/max, failures;
#   3. escrow bytes per point by kind, and zlib on the eigenvector cache;
#   with TABLE=1, also the server's peak memory for one Embed of the table scan.
# Starts its own pointmark-server on a free loopback port with a temporary
# data dir (then one on /dev/shm, where fsync is free, and one under strace to
# sum the fsyncs), and removes everything on exit, failure or Ctrl-C.
#
#   bench/server_bench.sh [BUILD_DIR] [DATA_DIR]
#
# Environment: RUNS (3) timed repetitions; CLIENTS (8) and REQUESTS (16) for
# the load; SERVE_FLAGS extra `serve` flags (e.g. "--workers 1") for every
# server started; LOAD_CSV=FILE keeps the load's per-request CSV; TABLE=1 also embeds
# DATA_DIR/table_scene_lms400.ply (460k points, minutes) for the size table.
# Needs the targets pointmark-server, pointmark, pointmark-lab, embed_timeline
# and verify_load of BUILD_DIR (default build); strace (optional) for the
# fsync accounting.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
data=${2:-../shared/data}
runs=${RUNS:-3}
clients=${CLIENTS:-8}
requests=${REQUESTS:-16}
server_bin="$build/server/pointmark-server"
client="$build/client/pointmark"
lab="$build/lab/pointmark-lab"
for exe in "$server_bin" "$client" "$lab" "$build/bench/embed_timeline" "$build/bench/verify_load"; do
  [ -x "$exe" ] || { echo "server_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done
bunny="$data/bunny.ply"
[ -f "$bunny" ] || bunny=tests/fixtures/bunny.ply

work=$(mktemp -d)
shm_work=""
server_pid=""
waited_pid=""  # the server, or strace when it runs the server
cleanup() {
  if [ -n "$server_pid" ]; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$waited_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
  [ -n "$shm_work" ] && rm -rf "$shm_work"
  return 0
}
trap cleanup EXIT
trap 'exit 130' INT TERM

load() { uptime | sed 's/.*load average: //'; }

# start_server DIR [strace]: init an escrow in DIR, serve it on a free port
# (under strace, tracing its fsyncs into DIR/strace.txt); sets server_pid,
# POINTMARK_SERVER, POINTMARK_TOKEN.
start_server() {
  local dir=$1 port=""
  local wrap=()
  if [ "${2:-}" = strace ]; then
    wrap=(strace -f --seccomp-bpf -qq -T -e 'trace=openat,fsync,fdatasync' -o "$dir/strace.txt")
  fi
  "$server_bin" init --data-dir "$dir/escrow" --log-level warn | tail -n 1 >"$dir/admin.token"
  POINTMARK_TOKEN=$(cat "$dir/admin.token")
  export POINTMARK_TOKEN
  # shellcheck disable=SC2086  # SERVE_FLAGS is a list of flags
  "${wrap[@]}" "$server_bin" serve --data-dir "$dir/escrow" --listen 127.0.0.1:0 \
    --shutdown-grace-seconds 5 ${SERVE_FLAGS:-} >"$dir/server.log" 2>&1 &
  waited_pid=$!
  server_pid=$waited_pid
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$dir/server.log" | head -n 1)
    [ -n "$port" ] && break
    kill -0 "$waited_pid" 2>/dev/null || { cat "$dir/server.log" >&2; exit 1; }
    sleep 0.1
  done
  if [ ${#wrap[@]} -gt 0 ]; then server_pid=$(pgrep -P "$waited_pid"); fi
  [ -n "$port" ] || { echo "server did not start" >&2; cat "$dir/server.log" >&2; exit 1; }
  export POINTMARK_SERVER="127.0.0.1:$port"
  "$client" health >/dev/null
}

stop_server() {
  kill -TERM "$server_pid"
  wait "$waited_pid" || true
  server_pid=""
}

# timed FILE CMD...: runs CMD, appends "wall_s max_rss_kB cpu_s" to FILE
# (cpu = user + system of CMD itself).
timed() {
  local out=$1
  shift
  /usr/bin/time -f "%e %M %U %S" -o "$work/time.txt" "$@" >"$work/cmd.out" 2>"$work/cmd.err" ||
    { cat "$work/cmd.err" >&2; return 1; }
  awk '{printf "%s %s %.2f\n", $1, $2, $3 + $4}' "$work/time.txt" >>"$out"
}
# CPU seconds (user + system, all threads) the server has used so far.
server_cpu() {
  awk -v hz="$(getconf CLK_TCK)" '{sub(/.*\) /, ""); printf "%.2f\n", ($12 + $13) / hz}' \
    "/proc/$server_pid/stat"
}
median() { sort -g | awk '{v[NR]=$1} END {print v[int((NR+1)/2)]}'; }
col() { awk -v c="$1" '{print $c}' "$2"; }
# Server-side duration_ms of the last logged call of RPC.
last_duration() { grep "rpc=$1 " "$2" | tail -n 1 | sed 's/.*duration_ms=\([0-9.]*\).*/\1/'; }

mkdir -p "$work/a"
start_server "$work/a"
log="$work/a/server.log"
workers=$(sed -n 's/.*workers=\([0-9]*\).*/\1/p' "$log" | head -n 1)
"$lab" keygen --out "$work/lab.key" >/dev/null

echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average at start: $(load):"
echo
echo "Server: \`pointmark-server serve --listen 127.0.0.1:0${SERVE_FLAGS:+ $SERVE_FLAGS}\`: workers=$workers (its log), core threads = cores unless set in the flags; data dir on $(df -P "$work" | awk 'NR==2 {print $1}')."
echo

# ---- 1. Embed: lab vs gRPC, interleaved so drifting load hits both alike.
db_before=$(python3 bench/escrow_size.py dbsize "$work/a/escrow")
: >"$work/lab.t"; : >"$work/cli.t"; : >"$work/srv.t"; : >"$work/cpu.t"
for i in $(seq 1 "$runs"); do
  timed "$work/lab.t" "$lab" embed --in "$bunny" --out "$work/lab-marked.ply" \
    --key-file "$work/lab.key" --record "$work/lab.rec" --quiet
  cpu0=$(server_cpu)
  timed "$work/cli.t" "$client" embed "$bunny" --out "$work/marked-$i.ply" \
    --external-id "bench-$i" --quiet --json
  cpu1=$(server_cpu)
  # client + server CPU of this embed
  awk -v a="$cpu0" -v b="$cpu1" -v c="$(tail -n 1 "$work/cli.t" | awk '{print $3}')" \
    'BEGIN {printf "%.2f\n", b - a + c}' >>"$work/cpu.t"
  cp "$work/cmd.out" "$work/embed-$i.json"
  last_duration Embed "$log" >>"$work/srv.t"
done
db_after=$(python3 bench/escrow_size.py dbsize "$work/a/escrow")
: >"$work/reuse.t"; : >"$work/reuse-srv.t"
for i in $(seq 1 "$runs"); do
  timed "$work/reuse.t" "$client" embed "$bunny" --out "$work/reused.ply" \
    --external-id "bench-1" --quiet --json
  grep -q '"reused": true' "$work/cmd.out" || { echo "repeat was not reused" >&2; exit 1; }
  last_duration Embed "$log" >>"$work/reuse-srv.t"
done
asset=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["asset_id"])' "$work/embed-1.json")
cmp -s "$work/reused.ply" "$work/marked-1.ply" || { echo "reused bytes differ" >&2; exit 1; }

lab_s=$(col 1 "$work/lab.t" | median)
cli_s=$(col 1 "$work/cli.t" | median)
srv_ms=$(median <"$work/srv.t")
lab_cpu=$(col 3 "$work/lab.t" | median)
cli_cpu=$(median <"$work/cpu.t")
echo "### Embed of $(basename "$bunny") (56/3/10 defaults), wall s, median of $runs (load average now: $(load))"
echo
echo "| what | command | wall s (runs) | median | CPU s user+sys (runs) | median | peak RSS MB |"
echo "|---|---|---|---|---|---|---|"
echo "| lab CLI | \`pointmark-lab embed --in bunny.ply --out m.ply --key-file k --record r --quiet\` | $(col 1 "$work/lab.t" | paste -sd' ') | $lab_s | $(col 3 "$work/lab.t" | paste -sd' ') | $lab_cpu | $(($(col 2 "$work/lab.t" | sort -g | tail -n 1) / 1024)) |"
echo "| gRPC client, new external id each run (CPU: client + server) | \`pointmark embed bunny.ply --out m.ply --external-id bench-i --quiet --json\` | $(col 1 "$work/cli.t" | paste -sd' ') | $cli_s | $(paste -sd' ' "$work/cpu.t") | $cli_cpu | $(($(col 2 "$work/cli.t" | sort -g | tail -n 1) / 1024)) (client) |"
echo "| same, server's own duration_ms (log) | | $(paste -sd' ' "$work/srv.t") ms | $srv_ms ms | | | |"
echo "| idempotent repeat (same id and bytes: reused) | \`pointmark embed bunny.ply ... --external-id bench-1\` | $(col 1 "$work/reuse.t" | paste -sd' ') | $(col 1 "$work/reuse.t" | median) | | | |"
echo "| same, server's duration_ms | | $(paste -sd' ' "$work/reuse-srv.t") ms | $(median <"$work/reuse-srv.t") ms | | | |"
echo
echo "Ratio gRPC / lab (medians): wall **$(awk -v a="$cli_s" -v b="$lab_s" 'BEGIN {printf "%.2f", a / b}')** (target <= 1.2), CPU $(awk -v a="$cli_cpu" -v b="$lab_cpu" 'BEGIN {printf "%.2f", a / b}') (less sensitive to other load)."
echo

echo "### Where the server's Embed time goes (\`embed_timeline --runs $runs\`, load average now: $(load))"
echo
"$build/bench/embed_timeline" --server "$POINTMARK_SERVER" --file "$bunny" --id-prefix tl --runs "$runs"
echo

# ---- 2. Verify under load.
echo "### Verify of the marked bunny against asset $asset, default registration (auto)"
echo
echo "Server WorkLimiter: workers=$workers (heavy steps at once; more calls queue)."
echo "\`wait\` = from the server's 'upload received' to its 'parse' event (escrow reads + WorkLimiter queue)."
echo
echo "Baseline, 1 client x 3 (load average before: $(load)):"
echo
"$build/bench/verify_load" --server "$POINTMARK_SERVER" --asset "$asset" \
  --file "$work/marked-1.ply" --clients 1 --requests 3
echo
echo "Load, $clients clients x $requests (load average before: $(load)):"
echo
"$build/bench/verify_load" --server "$POINTMARK_SERVER" --asset "$asset" \
  --file "$work/marked-1.ply" --clients "$clients" --requests "$requests" --csv "$work/load.csv" ||
  echo "**some requests failed (see stderr)**"
if [ -n "${LOAD_CSV:-}" ]; then cp "$work/load.csv" "$LOAD_CSV"; fi
echo
verify_calls=$(grep -c "rpc=Verify .*status=" "$log" || true)
bad=$(grep 'rpc=Verify ' "$log" | grep -vc 'status=OK' | tr -d ' ' || true)
echo "Server log: $verify_calls Verify calls logged, $bad not OK; load average after: $(load)."
echo

# ---- 3. Escrow size.
table_asset=()
if [ "${TABLE:-0}" = 1 ] && [ -f "$data/table_scene_lms400.ply" ]; then
  timed "$work/table.t" "$client" embed "$data/table_scene_lms400.ply" --out "$work/table-marked.ply" \
    --external-id table --quiet --json
  table_asset=("$(python3 -c 'import json,sys; print(json.load(sys.stdin)["asset_id"])' <"$work/cmd.out")")
  echo "table_scene_lms400 embed through gRPC: $(col 1 "$work/table.t") s wall, server $(last_duration Embed "$log") ms (load average: $(load))."
  echo
fi
echo "### Escrow size per asset (\`bench/escrow_size.py sizes\`)"
echo
python3 bench/escrow_size.py sizes "$work/a/escrow" "$asset" "${table_asset[@]}"
echo
echo "Database growth (page_count x page_size) over the $runs bunny embeds: $((db_after - db_before)) bytes, $(((db_after - db_before) / runs)) per asset."
echo
echo "### Compressing the eigenvector cache (\`bench/escrow_size.py compress\`, load average: $(load))"
echo
python3 bench/escrow_size.py compress "$work/a/escrow" "$asset"
echo
stop_server

# ---- 1b. The same Embed with the escrow on tmpfs, where fsync costs nothing.
if [ -d /dev/shm ]; then
  shm_work=$(mktemp -d -p /dev/shm)
  start_server "$shm_work"
  echo "### Same Embed timeline with the data dir on tmpfs (/dev/shm: fsync is free; load average: $(load))"
  echo
  "$build/bench/embed_timeline" --server "$POINTMARK_SERVER" --file "$bunny" --id-prefix shm --runs "$runs"
  : >"$work/shm.t"
  for i in $(seq 1 "$runs"); do
    timed "$work/shm.t" "$client" embed "$bunny" --out "$work/shm-marked.ply" --external-id "shm-cli-$i" --quiet
  done
  echo
  echo "Real client on tmpfs: $(col 1 "$work/shm.t" | paste -sd' ') s, median $(col 1 "$work/shm.t" | median) s (disk above: $cli_s s)."
  stop_server
fi
echo

# ---- 1c. fsync accounting: the same Embed on disk, the server under strace.
if command -v strace >/dev/null; then
  mkdir -p "$work/c"
  start_server "$work/c" strace
  first=$(($(wc -l <"$work/c/strace.txt") + 1))
  echo "### fsync time inside the server's Embed (strace -f -T on the disk escrow, $runs embeds; load average: $(load))"
  echo
  echo "Timeline under strace (strace slows traced calls a little):"
  echo
  "$build/bench/embed_timeline" --server "$POINTMARK_SERVER" --file "$bunny" --id-prefix st --runs "$runs"
  echo
  python3 bench/fsync_account.py "$work/c/strace.txt" "$first" "$runs"
  echo
  echo "Blob fsyncs of the eigenvector cache run on core's worker threads (basis_sink), so they overlap each other and the other thread's eigen solve: the sum is an upper bound on the wall time they add."
  stop_server
fi

# ---- 1d. Server peak memory for one large Embed: a fresh server, one call.
if [ "${TABLE:-0}" = 1 ] && [ -f "$data/table_scene_lms400.ply" ]; then
  echo
  mkdir -p "$work/d"
  start_server "$work/d"
  idle_kb=$(awk '/^VmHWM/ {print $2}' "/proc/$server_pid/status")
  "$client" embed "$data/table_scene_lms400.ply" --out "$work/d/marked.ply" --quiet >/dev/null
  peak_kb=$(awk '/^VmHWM/ {print $2}' "/proc/$server_pid/status")
  in_kb=$(($(stat -c %s "$data/table_scene_lms400.ply") / 1024))
  echo "### Server peak memory for one Embed of table_scene_lms400.ply (fresh server; load average: $(load))"
  echo
  echo "| input file | server VmHWM before the call | after the call |"
  echo "|---|---|---|"
  echo "| $((in_kb / 1024)) MB | $((idle_kb / 1024)) MB | $((peak_kb / 1024)) MB |"
  stop_server
fi
echo
echo "Load average at the end: $(load)."
