# Sourced by the server benchmarks (load_test.sh, copies_bench.sh): starts and
# stops one pointmark-server on a free loopback port. Needs $work (a temporary
# dir holding escrow/), $server_bin, $client and the array serve_flags; extra
# flags may come in $SERVE_FLAGS.

# start_server NAME: serve $work/escrow, logging to $work/server-NAME.log; sets
# server_pid, workers and POINTMARK_SERVER.
start_server() {
  local port="" log="$work/server-$1.log"
  # shellcheck disable=SC2086  # SERVE_FLAGS is a list of flags
  "$server_bin" serve --data-dir "$work/escrow" --listen 127.0.0.1:0 "${serve_flags[@]}" \
    ${SERVE_FLAGS:-} >"$log" 2>&1 &
  server_pid=$!
  for _ in $(seq 1 100); do
    port=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$log" | head -n 1)
    [ -n "$port" ] && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$log" >&2; exit 2; }
    sleep 0.1
  done
  [ -n "$port" ] || { echo "server did not start" >&2; cat "$log" >&2; exit 2; }
  workers=$(sed -n 's/.*workers=\([0-9]*\).*/\1/p' "$log" | head -n 1)
  export POINTMARK_SERVER="127.0.0.1:$port"
  "$client" health >/dev/null
}

stop_server() {
  kill -TERM "$server_pid"
  wait "$server_pid" || true
  server_pid=""
}
