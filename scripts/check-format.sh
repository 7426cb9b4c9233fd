#!/usr/bin/env bash
# Fails when a tracked C++ file differs from what clang-format makes of it
# under the repository's .clang-format. Fix with: clang-format -i FILE...
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
if ! clang-format --dry-run --Werror "${files[@]}"; then
  echo "check-format: the files above are not clang-formatted" >&2
  exit 1
fi
echo "check-format: ${#files[@]} files clang-formatted"
