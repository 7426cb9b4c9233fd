#!/usr/bin/env bash
# The eigenvector cache's size budget (issue 17; docs/performance.md, "Cache
# budget"): what the escrow keeps per point with the cache and without it, and
# what a Verify costs with a hit and with a miss.
#   1. Bytes per point, by kind, of one Embed of the bunny on a server with the
#      cache (the default) and on one with --basis-cache-budget-bytes 0 (off),
#      read from each escrow (blob sizes of the asset's rows, the rows' bytes).
#   2. Verify of the marked bunny, ROUNDS rounds alternating three servers:
#      hit (default cache), miss (cache off: every basis recomputed and checked
#      against the record's eigenvalues, nothing written), and miss then
#      cached again (a budget of 1.5 assets, two assets verified in turn, so
#      each Verify finds its cache evicted by the other's). The server's own
#      duration_ms of each Verify call, median per kind.
# Starts its servers on free loopback ports with temporary data dirs and
# removes them on exit. Prints Markdown.
#
#   bench/cache_budget_bench.sh [BUILD_DIR]
#   bench/write_doc.py cache_budget -- bench/cache_budget_bench.sh build
#
# Environment: ROUNDS (5).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
rounds=${ROUNDS:-5}
server_bin="$build/server/pointmark-server"
client="$build/client/pointmark"
for exe in "$server_bin" "$client"; do
  [ -x "$exe" ] || { echo "cache_budget_bench.sh: missing $exe (build it first)" >&2; exit 2; }
done
model=tests/fixtures/bunny.ply
work=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  rm -rf "$work"
  return 0
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# serve NAME [FLAGS...]: init $work/NAME, serve it; sets addr; token in $work/NAME.token.
serve() {
  local name=$1 log="$work/$1.log" port=""
  shift
  "$server_bin" init --data-dir "$work/$name" | tail -n 1 >"$work/$name.token"
  "$server_bin" serve --data-dir "$work/$name" --listen 127.0.0.1:0 "$@" >"$log" 2>&1 &
  pids+=($!)
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$log" | head -n 1)
    [ -n "$port" ] && break
    sleep 0.1
  done
  [ -n "$port" ] || { echo "server $name did not start" >&2; cat "$log" >&2; exit 2; }
  addr="127.0.0.1:$port"
}
pm() {  # pm NAME ARGS...: the client against server NAME
  local name=$1
  shift
  POINTMARK_TOKEN=$(cat "$work/$name.token") "$client" --server "${addrs[$name]}" --quiet "$@"
}
embed() {  # embed NAME FILE OUT: prints the asset id
  pm "$1" embed "$2" -o "$3" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["asset_id"])'
}
declare -A addrs
serve on
addrs[on]=$addr
serve off --basis-cache-budget-bytes 0
addrs[off]=$addr

on_id=$(embed on "$model" "$work/on.ply")
off_id=$(embed off "$model" "$work/off.ply")

# Bytes per point of one asset, by kind, from its escrow.
sizes() {
  python3 - "$work/$1" "$2" <<'PY'
import os, sqlite3, sys
data, asset = sys.argv[1], sys.argv[2]
db = sqlite3.connect(f"file:{os.path.join(data, 'escrow.db')}?mode=ro", uri=True)
size = lambda h: os.stat(os.path.join(data, "blobs", h[:2], h[2:])).st_size
orig, marked, record, points = db.execute(
    "SELECT original_blob, marked_blob, record_blob, point_count FROM assets WHERE id = ?", (asset,)).fetchone()
derived = sum(size(h) for (h,) in db.execute("SELECT blob_hash FROM asset_derived WHERE asset_id = ?", (asset,)))
cache = sum(size(h) for (h,) in db.execute("SELECT blob_hash FROM asset_patch_cache WHERE asset_id = ?", (asset,)))
rows = sum(n or 0 for (n,) in db.execute(
    "SELECT length(id)+length(name)+length(params_json)+length(distortion_json)+64*4 FROM assets WHERE id = ?", (asset,)))
rows += sum(n for (n,) in db.execute("SELECT COUNT(*) * 150 FROM asset_patch_cache WHERE asset_id = ?", (asset,)))
beyond = size(marked) + size(record) + derived + cache + rows
f = lambda b: f"{b / points:.1f}"
print(" | ".join([f(size(orig)), f(size(marked)), f(size(record)), f(derived), f(cache), f(rows), f(beyond)]))
PY
}
echo "Run of $(date -u +%FT%TZ), $(nproc) cores, load average at start: $(uptime | sed 's/.*load average: //'); model $model (34,835 points), default parameters."
echo
echo "### Escrow bytes per point, with the cache and without it"
echo
echo "| cache | original | marked | record (eigenvalues) | registration features and identify signature | eigenvector cache | rows (estimate) | beyond the original |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|"
echo "| on (default) | $(sizes on "$on_id") |"
echo "| off (\`--basis-cache-budget-bytes 0\`) | $(sizes off "$off_id") |"
echo

# A budget of 1.5 bunny caches, two assets verified in turn.
cache_bytes=$(python3 - "$work/on" "$on_id" <<'PY'
import os, sqlite3, sys
data, asset = sys.argv[1], sys.argv[2]
db = sqlite3.connect(f"file:{os.path.join(data, 'escrow.db')}?mode=ro", uri=True)
print(sum(os.stat(os.path.join(data, "blobs", h[:2], h[2:])).st_size
          for (h,) in db.execute("SELECT blob_hash FROM asset_patch_cache WHERE asset_id = ?", (asset,))))
PY
)
serve budget --basis-cache-budget-bytes $((cache_bytes * 3 / 2))
addrs[budget]=$addr
# The second asset: the same cloud moved by 1 mm, so that it is a new original.
python3 - "$model" "$work/moved.ply" <<'PY'
import struct, sys
data = open(sys.argv[1], "rb").read()
head = data.index(b"end_header\n") + len(b"end_header\n")
body = bytearray(data[head:])
for i in range(0, len(body) - 11, 12):
    x, y, z = struct.unpack_from("<fff", body, i)
    struct.pack_into("<fff", body, i, x + 0.001, y, z)
open(sys.argv[2], "wb").write(data[:head] + bytes(body))
PY
budget_a=$(embed budget "$model" "$work/budget-a.ply")
budget_b=$(embed budget "$work/moved.ply" "$work/budget-b.ply")

for _ in $(seq 1 "$rounds"); do
  pm on verify --asset "$on_id" "$work/on.ply" >/dev/null
  pm off verify --asset "$off_id" "$work/off.ply" >/dev/null
  pm budget verify --asset "$budget_a" "$work/budget-a.ply" >/dev/null
  pm budget verify --asset "$budget_b" "$work/budget-b.ply" >/dev/null
done
median_ms() {  # median duration_ms of the Verify calls in a server log, calls, patches recomputed
  local recomputed
  recomputed=$(grep -c 'recomputing eigenvectors' "$work/$1.log" || true)
  grep 'rpc=Verify ' "$work/$1.log" | sed 's/.*duration_ms=\([0-9.]*\).*/\1/' |
    python3 -c 'import statistics,sys; v=[float(x) for x in sys.stdin]; print(f"{statistics.median(v):.0f} | {len(v)} | '"$recomputed"'")'
}
hit=$(median_ms on)
echo "### Verify of the marked bunny: a hit and a miss ($rounds rounds, servers alternating)"
echo
echo "| cache | Verify, server ms (median) | calls | patches recomputed |"
echo "|---|---:|---:|---:|"
echo "| hit (cache on) | $hit |"
echo "| miss, cache off (recomputed and checked, not written) | $(median_ms off) |"
echo "| miss under a budget (recomputed, checked, cached again, the other asset's dropped) | $(median_ms budget) |"
echo
echo "Command: \`bench/cache_budget_bench.sh\` (ROUNDS=$rounds)."
