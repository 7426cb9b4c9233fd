#!/usr/bin/env bash
# Replicas on one PostgreSQL (issue 17; docs/performance.md, "Replicas on
# PostgreSQL"): Embeds per minute with one server on SQLite, one server on
# PostgreSQL and two servers on one PostgreSQL sharing one blob dir, then the
# latency PostgreSQL adds per call against SQLite.
#   1. Throughput: CLIENTS clients (bench/mixed_load --fresh yes) embed new
#      generated surfaces of POINTS points (the bunny's count) for DURATION
#      seconds, each call a new original with a new external id; with two
#      replicas half the clients call each one. Embeds per minute = OK Embeds
#      / wall (to the end of the last call).
#   2. Per-call latency, one call at a time: CALLS ListAssets (one audited
#      read: authentication, a page of rows, an audit entry) and EMBEDS small
#      Embeds (2,000 points) against each backend, alternating backends in
#      ROUNDS rounds; p50 per backend and the difference.
# Starts its own PostgreSQL (initdb and pg_ctl in a temporary dir, loopback;
# as the postgres user when run as root) and servers on free ports, and
# removes everything on exit. Prints Markdown.
#
#   bench/replicas_bench.sh [BUILD_DIR]
#   bench/write_doc.py replicas -- bench/replicas_bench.sh build
#
# Environment: CLIENTS (4), DURATION (60 s), POINTS (34835), CALLS (200),
# EMBEDS (20), ROUNDS (3).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
clients=${CLIENTS:-4}
duration=${DURATION:-60}
calls=${CALLS:-200}
embeds=${EMBEDS:-20}
rounds=${ROUNDS:-3}
points=${POINTS:-34835}
server_bin="$build/server/pointmark-server"
load_bin="$build/bench/mixed_load"
for exe in "$server_bin" "$load_bin"; do
  [ -x "$exe" ] || { echo "replicas_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done
pg_bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1)
[ -x "$pg_bin/initdb" ] || { echo "replicas_bench.sh: no PostgreSQL (apt-get install postgresql)" >&2; exit 2; }
medium=tests/fixtures/bunny.ply

work=$(mktemp -d)
pids=()
as_pg=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  [ -d "$work/pg" ] && "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$work/pg/data" -m fast -w stop >/dev/null 2>&1
  rm -rf "$work"
  return 0
}
trap cleanup EXIT
trap 'exit 130' INT TERM

mkdir -p "$work/pg"
if [ "$(id -u)" -eq 0 ]; then
  chown postgres "$work" "$work/pg"
  as_pg=(runuser -u postgres --)
fi
pg_port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
"${as_pg[@]}" "$pg_bin/initdb" -D "$work/pg/data" -U pointmark --auth=trust -E UTF8 \
  --locale=C.UTF-8 >/dev/null
# Durable as in production (fsync and synchronous_commit on, the defaults).
"${as_pg[@]}" "$pg_bin/pg_ctl" -D "$work/pg/data" -l "$work/pg/log" -w \
  -o "-c listen_addresses=127.0.0.1 -p $pg_port -k $work/pg" start >/dev/null
pg_url() { echo "postgresql://pointmark@127.0.0.1:$pg_port/$1"; }
"${as_pg[@]}" "$pg_bin/createdb" -h 127.0.0.1 -p "$pg_port" -U pointmark escrow

# serve NAME DIR [FLAGS...]: starts a server, appends its pid to pids, sets addr.
serve() {
  local name=$1 dir=$2 log="$work/server-$1.log" port=""
  shift 2
  "$server_bin" serve --data-dir "$dir" --listen 127.0.0.1:0 "$@" >"$log" 2>&1 &
  pids+=($!)
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$log" | head -n 1)
    [ -n "$port" ] && break
    sleep 0.1
  done
  [ -n "$port" ] || { echo "server $name did not start" >&2; cat "$log" >&2; exit 2; }
  addr="127.0.0.1:$port"
}
stop_all() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  pids=()
}

"$server_bin" init --data-dir "$work/sqlite" --log-level warn | tail -n 1 >"$work/sqlite.token"
"$server_bin" init --data-dir "$work/shared" --database "$(pg_url escrow)" --log-level warn |
  tail -n 1 >"$work/pg.token"

# embeds_per_minute CSV...: OK Embeds over the longest wall of the runs.
summarize() {
  python3 - "$@" <<'PY'
import csv, sys
ok = 0
wall = 0.0
for path in sys.argv[1:]:
    rows = list(csv.DictReader(open(path)))
    good = [r for r in rows if r["code"] == "OK" and r["kind"] == "Embed"]
    ok += len(good)
    if rows:
        wall = max(wall, max(float(r["start_ms"]) + float(r["latency_ms"]) for r in rows) / 1000)
print(f"{ok} {wall:.1f} {60 * ok / wall if wall else 0:.1f}")
PY
}
# p50 of the OK latencies of one kind over several CSVs.
p50() {
  python3 - "$@" <<'PY'
import csv, sys
kind, paths = sys.argv[1], sys.argv[2:]
v = sorted(float(r["latency_ms"]) for p in paths for r in csv.DictReader(open(p))
           if r["code"] == "OK" and r["kind"] == kind)
print(f"{v[len(v) // 2]:.1f}" if v else "nan")
PY
}
load() {  # load SERVER TOKEN PREFIX CLIENTS: the throughput run
  POINTMARK_TOKEN=$2 "$load_bin" --server "$1" --clouds small --small-points "$points" --fresh yes \
    --seed "$((${#3} * 31 + $4))" --mix 100:0:0 --clients "$4" --duration "$duration" --id-prefix "$3" \
    --csv "$work/$3.csv" >"$work/$3.out" || { cat "$work/$3.out" >&2; exit 1; }
}

echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average at start: $(uptime | sed 's/.*load average: //'); PostgreSQL $("$pg_bin/postgres" --version | awk '{print $3}') on the same machine (loopback, fsync on)."
echo
echo "### Throughput: Embeds of new $points-point clouds ($clients clients, $duration s)"
echo
echo "| servers | database | Embeds | wall (s) | Embeds per minute | ratio to one server on SQLite |"
echo "|---|---|---:|---:|---:|---:|"
serve sqlite "$work/sqlite"
load "$addr" "$(cat "$work/sqlite.token")" sqlite1 "$clients"
stop_all
read -r n w base <<<"$(summarize "$work/sqlite1.csv")"
echo "| 1 | SQLite | $n | $w | $base | 1.00 |"
serve pg1 "$work/shared" --database "$(pg_url escrow)"
load "$addr" "$(cat "$work/pg.token")" pg1 "$clients"
stop_all
read -r n w rate <<<"$(summarize "$work/pg1.csv")"
echo "| 1 | PostgreSQL | $n | $w | $rate | $(python3 -c "print(f'{$rate/$base:.2f}')") |"
serve pg2a "$work/shared" --database "$(pg_url escrow)"
a=$addr
serve pg2b "$work/shared" --database "$(pg_url escrow)"
b=$addr
load "$a" "$(cat "$work/pg.token")" pg2a $((clients / 2)) &
la=$!
load "$b" "$(cat "$work/pg.token")" pg2b $((clients - clients / 2)) &
lb=$!
wait "$la"
wait "$lb"
stop_all
read -r n w rate <<<"$(summarize "$work/pg2a.csv" "$work/pg2b.csv")"
echo "| 2 | PostgreSQL (one blob dir) | $n | $w | $rate | $(python3 -c "print(f'{$rate/$base:.2f}')") |"
echo

echo "### Latency per call, one call at a time ($rounds rounds, backends alternating)"
echo
serve lat-sqlite "$work/sqlite"
sqlite_addr=$addr
serve lat-pg "$work/shared" --database "$(pg_url escrow)"
pg_addr=$addr
for r in $(seq 1 "$rounds"); do
  for backend in sqlite pg; do
    addr_var="${backend}_addr"
    POINTMARK_TOKEN=$(cat "$work/$backend.token") "$load_bin" --server "${!addr_var}" \
      --medium "$medium" --clouds small --small-points 2000 --mix 0:0:100 --clients 1 \
      --calls "$calls" --duration 3600 --id-prefix "l$r$backend" --csv "$work/list-$backend-$r.csv" \
      >/dev/null
    POINTMARK_TOKEN=$(cat "$work/$backend.token") "$load_bin" --server "${!addr_var}" \
      --medium "$medium" --clouds small --small-points 2000 --fresh yes --mix 100:0:0 --clients 1 \
      --calls "$embeds" --duration 3600 --id-prefix "e$r$backend" --csv "$work/embed-$backend-$r.csv" \
      >/dev/null
  done
done
stop_all
echo "| call | SQLite p50 (ms) | PostgreSQL p50 (ms) | added by PostgreSQL (ms) |"
echo "|---|---:|---:|---:|"
for kind in ListAssets Embed; do
  file=list
  [ "$kind" = Embed ] && file=embed
  s=$(p50 "$kind" "$work/$file-sqlite-"*.csv)
  p=$(p50 "$kind" "$work/$file-pg-"*.csv)
  label="$kind ($calls per round)"
  [ "$kind" = Embed ] && label="Embed, 2,000 points ($embeds per round)"
  echo "| $label | $s | $p | $(python3 -c "print(f'{$p-$s:+.1f}')") |"
done
echo
echo "Command: \`bench/replicas_bench.sh\` (CLIENTS=$clients DURATION=$duration POINTS=$points CALLS=$calls EMBEDS=$embeds ROUNDS=$rounds)."
