#!/bin/sh
# Container entrypoint for pointmark-server.
#
#   pointmark-entrypoint [serve [FLAGS...]]   init the escrow if needed, then serve
#   pointmark-entrypoint CMD [ARGS...]        run CMD instead (e.g. pointmark, sh)
#
# First start: when $POINTMARK_DATA_DIR holds no escrow.db, runs
# `pointmark-server init`. Its last stdout line, the first admin token, goes
# to $POINTMARK_INIT_TOKEN_FILE (mode 0600) when that is set, else to stdout
# (the container log). "No escrow.db" rather than "empty directory" because a
# fresh volume may hold lost+found. With $POINTMARK_DATABASE (PostgreSQL,
# several replicas) there is no escrow.db: every replica tries init, and all
# but the first find the escrow initialised.
set -eu

: "${POINTMARK_DATA_DIR:=/var/lib/pointmark}"
export POINTMARK_DATA_DIR

if [ "$#" -gt 0 ] && [ "$1" != "serve" ]; then
  exec "$@"
fi
[ "$#" -gt 0 ] && shift

if [ -z "${POINTMARK_MASTER_KEY_FILE:-}" ] && [ -z "${POINTMARK_MASTER_KEY:-}" ]; then
  echo "pointmark-entrypoint: set POINTMARK_MASTER_KEY_FILE (a mounted secret) or" \
    "POINTMARK_MASTER_KEY; the master key must not live in the data volume (docs/deploy.md)" >&2
  exit 2
fi

if [ -n "${POINTMARK_DATABASE:-}" ]; then
  # Replicas on one PostgreSQL: whichever starts first initialises the escrow;
  # init's transaction is serialised by the database, so only one makes the
  # first key and admin token, and the others find the escrow initialised (or
  # the token file already made), which is fine here.
  token_file=${POINTMARK_INIT_TOKEN_FILE:-}
  if [ -n "$token_file" ] && [ -e "$token_file" ]; then
    : # initialised by an earlier start
  else
    err=$(mktemp)
    if out=$(pointmark-server init ${token_file:+--token-file "$token_file"} 2>"$err"); then
      cat "$err" >&2
      if [ -n "$token_file" ]; then
        printf '%s\n' "$out" >&2
      else
        printf '%s\n' "$out" | sed '$d' >&2
        echo "pointmark-entrypoint: first admin token (shown once; the server keeps only a hash):" >&2
        printf '%s\n' "$out" | tail -n 1
      fi
    elif ! grep -q -e "already holds an initialised escrow" -e "must name a new file" "$err"; then
      cat "$err" >&2
      rm -f "$err"
      exit 1
    fi
    rm -f "$err"
  fi
elif [ ! -e "$POINTMARK_DATA_DIR/escrow.db" ]; then
  echo "pointmark-entrypoint: no escrow in $POINTMARK_DATA_DIR, running init" >&2
  # `set -e` exits here, with init's status, if init fails.
  if [ -n "${POINTMARK_INIT_TOKEN_FILE:-}" ]; then
    # init makes the file itself (mode 0600, never over an existing one).
    pointmark-server init --token-file "$POINTMARK_INIT_TOKEN_FILE" >&2
  else
    out=$(pointmark-server init)
    printf '%s\n' "$out" | sed '$d' >&2
    echo "pointmark-entrypoint: first admin token (shown once; the server keeps only a hash):" >&2
    printf '%s\n' "$out" | tail -n 1
  fi
fi

exec pointmark-server serve "$@"
