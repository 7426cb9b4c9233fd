#!/usr/bin/env bash
# The systemd unit's first-start command, run as systemd would run it (issue
# 15, item 7): its ExecStartPre line from deploy/systemd/pointmark-server.service,
# with systemd's "$$" unescaped and the server path pointed at this build.
# What it must do: create the escrow, write the first admin token to a 0600
# file, print nothing of the token (the output is what the journal keeps),
# and do nothing on a second start.
#
#   tests/deploy/systemd_unit_test.sh PATH/TO/pointmark-server REPO_ROOT
set -euo pipefail
server=$1
unit=$2/deploy/systemd/pointmark-server.service
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

line=$(sed -n 's/^ExecStartPre=//p' "$unit")
[ -n "$line" ] || fail "no ExecStartPre in $unit"
# /bin/sh -c '...': take the quoted script, undo systemd's $$ escape.
script=$(printf '%s' "$line" | sed -n "s|^/bin/sh -c '\(.*\)'$|\1|p" | sed 's/\$\$/$/g')
[ -n "$script" ] || fail "ExecStartPre is not /bin/sh -c '...': $line"
script=${script//\/usr\/local\/bin\/pointmark-server/$server}

export POINTMARK_DATA_DIR=$tmp/state POINTMARK_MASTER_KEY_FILE=$tmp/master.key
mkdir -m 0700 "$POINTMARK_DATA_DIR"   # StateDirectory= makes it before the start
(umask 077 && openssl rand -hex 32 > "$POINTMARK_MASTER_KEY_FILE")
(umask 077 && /bin/sh -c "$script") > "$tmp/journal" 2>&1 || { cat "$tmp/journal"; fail "first start"; }

token_file=$POINTMARK_DATA_DIR/initial-admin-token
[ -f "$token_file" ] || { cat "$tmp/journal"; fail "no token file $token_file"; }
[ "$(stat -c %a "$token_file")" = 600 ] || fail "token file mode $(stat -c %a "$token_file")"
token=$(cat "$token_file")
[ ${#token} -ge 32 ] || fail "token file holds '${token}'"
grep -qF "$token" "$tmp/journal" && fail "the token is in the journal output"
grep -q "initial-admin-token" "$tmp/journal" || fail "the journal does not say where the token is"
[ -f "$POINTMARK_DATA_DIR/escrow.db" ] || fail "no escrow.db"

# Second start: the escrow exists, nothing is created or printed again.
before=$(sha256sum "$token_file")
/bin/sh -c "$script" > "$tmp/journal2" 2>&1 || { cat "$tmp/journal2"; fail "second start"; }
[ ! -s "$tmp/journal2" ] || { cat "$tmp/journal2"; fail "second start printed something"; }
[ "$(sha256sum "$token_file")" = "$before" ] || fail "second start changed the token file"
echo "systemd ExecStartPre: token in a 0600 file, not in the journal; second start a no-op"
