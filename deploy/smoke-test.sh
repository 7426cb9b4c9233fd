#!/usr/bin/env bash
# Container smoke test (docs/deploy.md, "Smoke test"): builds the image with
# the classic builder, starts a container as docs/deploy.md says, waits for its
# HEALTHCHECK to say healthy, reads the first admin token from the log, embeds
# and verifies a cloud with the host's client, restarts the container and
# verifies again, then stops it with SIGTERM while an Embed is in flight and
# checks that the Embed finished and the server drained.
#
#   deploy/smoke-test.sh [--no-build] [--client PATH]
#
# Needs a Docker engine (DOCKER_HOST) and the host's client (default
# build/client/pointmark). Containers use the host's network (the engine may
# have no bridge) and listen on a free loopback port. Run it after every change
# to the Dockerfile, deploy/ or scripts/install-deps.sh. Prints one line per
# step with its time; exit 0 when every step passed.
set -euo pipefail
cd "$(dirname "$0")/.."
build=1
client=build/client/pointmark
while [ $# -gt 0 ]; do
  case $1 in
    --no-build) build=0 ;;
    --client) client=$2; shift ;;
    *) echo "usage: $0 [--no-build] [--client PATH]" >&2; exit 2 ;;
  esac
  shift
done
image=pointmark:smoke
name=pointmark-smoke-$$
volume=pointmark-smoke-data-$$
tmp=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
cleanup() {
  docker rm -f "$name" >/dev/null 2>&1 || true
  docker volume rm "$volume" "$volume-2" >/dev/null 2>&1 || true
  rm -rf "$tmp"
}
trap cleanup EXIT
t0=$(date +%s.%N)
step() { awk -v a="$t0" -v b="$(date +%s.%N)" -v s="$1" 'BEGIN { printf "%-64s %6.1f s\n", s, b - a }'; t0=$(date +%s.%N); }
fail() { echo "FAIL: $*" >&2; docker logs "$name" 2>&1 | tail -20 >&2 || true; exit 1; }
[ -x "$client" ] || fail "no client at $client (build it: cmake --build build --target pointmark)"
pm() { "$client" --server "127.0.0.1:$port" --token "$token" "$@"; }

if [ "$build" = 1 ]; then
  docker build --network host -t "$image" . > "$tmp/build.log" 2>&1 ||
    { tail -30 "$tmp/build.log" >&2; fail "docker build"; }
  step "docker build (classic builder)"
fi
size=$(docker image inspect -f '{{.Size}}' "$image")
base=$(docker image inspect -f '{{.Size}}' debian:bookworm-slim)
printf 'image %s: %d MB; base debian:bookworm-slim here: %d MB; added by the image: %d MB\n' \
  "$image" $((size / 1000000)) $((base / 1000000)) $(((size - base) / 1000000))

wait_health() {  # the container's own HEALTHCHECK verdict
  for _ in $(seq 1 120); do
    case $(docker inspect -f '{{.State.Health.Status}}' "$name") in
      healthy) return 0 ;;
      unhealthy) fail "container unhealthy" ;;
    esac
    sleep 0.5
  done
  fail "not healthy after 60 s"
}

# As docs/deploy.md: a master key outside the volume, readable by uid 10001.
openssl rand -hex 32 > "$tmp/master.key" && chmod 400 "$tmp/master.key" && chown 10001 "$tmp/master.key"
docker volume create "$volume" >/dev/null
# The image's HEALTHCHECK command, checked every 2 s instead of 30 s.
docker run -d --name "$name" --network host --health-interval 2s \
  -e POINTMARK_LISTEN="127.0.0.1:$port" \
  -v "$volume:/var/lib/pointmark" \
  -v "$tmp/master.key:/run/secrets/master.key:ro" -e POINTMARK_MASTER_KEY_FILE=/run/secrets/master.key \
  "$image" >/dev/null
wait_health
step "first start: init, serve, HEALTHCHECK healthy"
token=$(docker logs "$name" 2>/dev/null | tail -n 1)
[ ${#token} -ge 32 ] || fail "no admin token on the log's last stdout line: '$token'"

# Smooth wavy sheets of 120,000 points, big enough that an Embed takes a few
# seconds; a different seed for the in-flight one (the same cloud again would
# reuse the cached bases and finish at once).
sheet() {
  awk -v seed="$1" 'BEGIN { srand(seed); for (i = 0; i < 400; i++) for (j = 0; j < 300; j++) {
    x = i / 40 + rand() * 0.02; y = j / 40 + rand() * 0.02;
    printf "%.5f %.5f %.5f\n", x, y, 0.3 * sin(x) * cos(0.8 * y) } }'
}
sheet 7 > "$tmp/sheet.xyz"
sheet 8 > "$tmp/sheet2.xyz"
asset=$(pm embed "$tmp/sheet.xyz" --out "$tmp/marked.xyz" --name sheet.xyz | sed -n 's/^asset_id: *//p')
[ -n "$asset" ] || fail "embed printed no asset_id"
[ -s "$tmp/marked.xyz" ] || fail "embed wrote no marked cloud"
step "embed 120,000 points from the host's client"
pm verify "$tmp/marked.xyz" --asset "$asset" > "$tmp/verify1" || fail "verify: $(cat "$tmp/verify1")"
step "verify the marked copy: present"

docker restart -t 40 "$name" >/dev/null
wait_health
step "docker restart: healthy again"
pm verify "$tmp/marked.xyz" --asset "$asset" > "$tmp/verify2" || fail "verify after restart"
step "verify after restart: present (escrow kept)"

# SIGTERM with an Embed in flight: the Embed must finish, the server drain.
pm embed "$tmp/sheet2.xyz" --out "$tmp/marked2.xyz" --name in-flight > "$tmp/embed2" 2>&1 &
embed_pid=$!
sleep 1.5
docker stop -t 40 "$name" >/dev/null
step "docker stop (SIGTERM) during an Embed"
wait "$embed_pid" || fail "the in-flight Embed failed: $(cat "$tmp/embed2")"
[ -s "$tmp/marked2.xyz" ] || fail "the in-flight Embed wrote nothing"
exit_code=$(docker inspect -f '{{.State.ExitCode}}' "$name")
[ "$exit_code" = 0 ] || fail "server exit code $exit_code"
docker logs "$name" > "$tmp/log" 2>&1
grep "received signal 15" "$tmp/log" | grep -q "NOT_SERVING, draining" || fail "no drain in the log"
# The in-flight Embed's log line comes after the signal's: it finished during the drain.
awk '/received signal 15/ { s = NR } /rpc=Embed .*status=OK/ { e = NR } END { exit !(s && e > s) }' \
  "$tmp/log" || fail "the Embed did not finish after SIGTERM (it was not in flight)"
echo "in-flight Embed finished during the drain; server exit code 0"

docker start "$name" >/dev/null
wait_health
asset2=$(pm assets list --json | python3 -c '
import json, sys
print(next(a["asset_id"] for a in json.load(sys.stdin)["assets"] if a["name"] == "in-flight"))')
pm verify "$tmp/marked2.xyz" --asset "$asset2" > /dev/null || fail "the drained Embed's asset"
step "the Embed acknowledged during the drain verifies"
docker rm -f "$name" >/dev/null

# The Kubernetes way (deploy/k8s): the first token to a 0600 file on the
# volume, never to the log.
docker volume create "$volume-2" >/dev/null
docker run -d --name "$name" --network host --health-interval 2s \
  -e POINTMARK_LISTEN="127.0.0.1:$port" -e POINTMARK_INIT_TOKEN_FILE=/var/lib/pointmark/initial-admin-token \
  -v "$volume-2:/var/lib/pointmark" \
  -v "$tmp/master.key:/run/secrets/master.key:ro" -e POINTMARK_MASTER_KEY_FILE=/run/secrets/master.key \
  "$image" >/dev/null
wait_health
token=$(docker exec "$name" cat /var/lib/pointmark/initial-admin-token)
mode=$(docker exec "$name" stat -c %a /var/lib/pointmark/initial-admin-token)
[ "$mode" = 600 ] || fail "token file mode $mode"
docker logs "$name" > "$tmp/log2" 2>&1
grep -qF "$token" "$tmp/log2" && fail "the token is in the container log"
pm tokens list > /dev/null || fail "the token from the file does not work"
docker rm -f "$name" >/dev/null
docker volume rm "$volume-2" >/dev/null
step "POINTMARK_INIT_TOKEN_FILE: token in a 0600 file, not in the log"
echo "smoke test passed"
