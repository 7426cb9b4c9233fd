#!/usr/bin/env bash
# The container entrypoint with POINTMARK_DATABASE (issue 17;
# docs/deploy.md, "Replicas on PostgreSQL"): three replicas started at once
# on one PostgreSQL and one data dir, as a Deployment's pods start. What it
# must do: every replica serves; exactly one initialises the escrow and shows
# the first admin token; that token works on another replica; a restart of a
# replica does not init again.
#
#   tests/deploy/entrypoint_replicas_test.sh BIN_DIR_WITH_pointmark-server CLIENT_BIN_DIR REPO_ROOT
set -euo pipefail
server_dir=$(cd "$1" && pwd)
client_dir=$(cd "$2" && pwd)
root=$(cd "$3" && pwd)
tmp=$(mktemp -d)
pids=()
as_pg=()
pg_bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1)
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  [ -d "$tmp/pg/data" ] && "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$tmp/pg/data" -m immediate -w stop >/dev/null 2>&1
  rm -rf "$tmp"
  return 0
}
trap cleanup EXIT
fail() { echo "FAIL: $*"; for f in "$tmp"/replica-*.log; do echo "--- $f"; cat "$f"; done; exit 1; }
[ -x "$pg_bin/initdb" ] || fail "no PostgreSQL server binaries (apt-get install postgresql)"

mkdir -p "$tmp/pg" "$tmp/bin"
if [ "$(id -u)" -eq 0 ]; then
  chown postgres "$tmp" "$tmp/pg"
  as_pg=(runuser -u postgres --)
fi
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
"${as_pg[@]}" "$pg_bin/initdb" -D "$tmp/pg/data" -U pointmark --auth=trust -E UTF8 --no-sync >/dev/null
"${as_pg[@]}" "$pg_bin/pg_ctl" -D "$tmp/pg/data" -l "$tmp/pg/log" -w \
  -o "-c listen_addresses=127.0.0.1 -p $port -k $tmp/pg -c fsync=off" start >/dev/null
"${as_pg[@]}" "$pg_bin/createdb" -h 127.0.0.1 -p "$port" -U pointmark pointmark

# The image's layout: pointmark-server, pointmark and pointmark-entrypoint on PATH.
ln -s "$server_dir/pointmark-server" "$tmp/bin/pointmark-server"
ln -s "$client_dir/pointmark" "$tmp/bin/pointmark"
ln -s "$root/deploy/docker-entrypoint.sh" "$tmp/bin/pointmark-entrypoint"
export PATH="$tmp/bin:$PATH"
export POINTMARK_DATABASE="postgresql://pointmark@127.0.0.1:$port/pointmark"
export POINTMARK_DATA_DIR="$tmp/blobs" POINTMARK_MASTER_KEY_FILE="$tmp/master.key"
export POINTMARK_LISTEN=127.0.0.1:0
(umask 077 && openssl rand -hex 32 >"$POINTMARK_MASTER_KEY_FILE")
mkdir -m 0700 "$POINTMARK_DATA_DIR"

start() {  # start N: replica N in the background, its output in replica-N.log
  pointmark-entrypoint serve >"$tmp/replica-$1.log" 2>&1 &
  pids+=($!)
}
wait_listening() {  # wait_listening N: prints the port; fails after 20 s
  local p=""
  for _ in $(seq 1 200); do
    p=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$tmp/replica-$1.log" | head -n 1)
    [ -n "$p" ] && { echo "$p"; return 0; }
    sleep 0.1
  done
  return 1
}
for n in 1 2 3; do start "$n"; done
ports=()
for n in 1 2 3; do
  p=$(wait_listening "$n") || fail "replica $n is not serving"
  ports+=("$p")
done

inits=$(grep -l "first admin token" "$tmp"/replica-*.log | wc -l)
[ "$inits" -eq 1 ] || fail "$inits replicas initialised the escrow, expected 1"
token=$(grep -h -A1 "first admin token" "$tmp"/replica-*.log | tail -n 1)
[[ "$token" == pmk_* ]] || fail "no admin token after the init line: '$token'"
for p in "${ports[@]}"; do
  POINTMARK_TOKEN=$token pointmark --server "127.0.0.1:$p" keys list >/dev/null ||
    fail "the admin token does not work on the replica at port $p"
done

# A replica restarted: no second init, no second token.
kill -TERM "${pids[2]}"
wait "${pids[2]}" || true
start 4
wait_listening 4 >/dev/null || fail "the restarted replica is not serving"
! grep -q "first admin token" "$tmp/replica-4.log" || fail "the restarted replica initialised again"
grep -q "pmk_" "$tmp/replica-4.log" && fail "the restarted replica printed a token"
echo "ok: 3 replicas started at once, 1 init, the token works on all; a restart did not init"
