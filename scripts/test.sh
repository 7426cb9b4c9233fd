#!/usr/bin/env bash
# Builds pointmark and runs the whole test suite with CTest.
#   scripts/test.sh              Release-grade build in build/, every test
#   scripts/test.sh --sanitize   AddressSanitizer + UBSan build in build-asan/, every test
#                                (the server tests spawn the sanitized server and client;
#                                the fuzz corpora are replayed through the sanitized parsers)
set -euo pipefail
cd "$(dirname "$0")/.."
# What the build and the tests need (Debian packages, buf, the manifest
# check's npm packages); quick when everything is there.
bash scripts/install-deps.sh
jobs=$(nproc)
if [ "${1:-}" = "--sanitize" ]; then
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Debug -DPOINTMARK_SANITIZE=ON \
    -DPOINTMARK_BUILD_BENCH=OFF -DPOINTMARK_BUILD_SERVICE=ON >/dev/null
  # server_tests depends on pointmark-server and pointmark, so they are built too.
  cmake --build build-asan -j "$jobs" --target core_tests evidence_tests storage_tests client_tests \
    server_tests \
    ply_replay pcd_replay xyz_replay record_replay correspondences_replay bearer_replay
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  ctest --test-dir build-asan -L 'core|evidence|storage|client|server|fuzz' --output-on-failure \
    -j "$jobs"
else
  cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPOINTMARK_BUILD_SERVICE=ON >/dev/null
  cmake --build build -j "$jobs"
  ctest --test-dir build --output-on-failure -j "$jobs"
fi
