#!/usr/bin/env bash
# The main job on the embedded default: installs what is needed, builds, starts
# a local pointmark server (SQLite escrow under ./data/demo), embeds the bundled
# bunny through the real client, verifies the marked copy and the unmarked
# original, embeds a second copy for another recipient and traces it, prints
# the reports, and stops the server.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
bash scripts/install-deps.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPOINTMARK_BUILD_SERVICE=ON >/dev/null
cmake --build build -j "$(nproc)" --target pointmark-server pointmark pointmark-lab

server="$root/build/server/pointmark-server"
client="$root/build/client/pointmark"
data="${POINTMARK_DEMO_DIR:-$root/data/demo}"
port="${POINTMARK_DEMO_PORT:-50551}"
mkdir -p "$data"

if [ ! -f "$data/admin.token" ]; then
  echo "== init: creating the escrow in $data"
  "$server" init --data-dir "$data" | tail -n 1 > "$data/admin.token"
  chmod 600 "$data/admin.token"
fi
export POINTMARK_SERVER="127.0.0.1:$port"
POINTMARK_TOKEN="$(cat "$data/admin.token")"
export POINTMARK_TOKEN

echo "== serve: pointmark-server on $POINTMARK_SERVER (log: $data/server.log)"
"$server" serve --data-dir "$data" --listen "$POINTMARK_SERVER" >"$data/server.log" 2>&1 &
server_pid=$!
trap 'kill -TERM $server_pid 2>/dev/null; wait $server_pid 2>/dev/null || true' EXIT
for _ in $(seq 1 100); do
  "$client" health >/dev/null 2>&1 && break
  sleep 0.2
done
"$client" health

echo "== embed: tests/fixtures/bunny.ply -> $data/bunny-marked.ply"
"$client" embed tests/fixtures/bunny.ply --out "$data/bunny-marked.ply" --name bunny \
  --external-id demo-bunny --json > "$data/embed.json"
cat "$data/embed.json"
asset=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["asset_id"])' "$data/embed.json")

echo "== verify the marked copy against asset $asset (expect: present)"
"$client" verify "$data/bunny-marked.ply" --asset "$asset"
echo "== verify the unmarked original against asset $asset (expect: absent)"
if "$client" verify tests/fixtures/bunny.ply --asset "$asset"; then
  echo "unexpected: the unmarked original was reported as marked" >&2
  exit 1
fi
echo "== a second copy for recipient bob: its own mark, the first copy's eigenvectors"
"$client" embed tests/fixtures/bunny.ply --out "$data/bunny-bob.ply" --name bunny --recipient bob \
  --external-id demo-bunny-bob
echo "== trace bob's copy against every copy of the bunny (expect: bob's present, the first absent)"
"$client" trace "$data/bunny-bob.ply" --asset "$asset"
echo "== done: escrow, claims and audit log are in $data"
