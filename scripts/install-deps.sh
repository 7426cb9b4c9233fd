#!/usr/bin/env bash
# Installs every Debian 12 package pointmark needs to build, test and benchmark.
# Idempotent: packages already present are skipped by apt.
#
#   scripts/install-deps.sh            build, test and benchmark
#   scripts/install-deps.sh --build    build only (the Dockerfile's build stage)
set -euo pipefail
BUILD_PACKAGES=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libeigen3-dev libspectra-dev libnanoflann-dev libopenblas-dev
  libssl-dev libsqlite3-dev libpq-dev zlib1g-dev liblzf-dev
  libspdlog-dev libfmt-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
)
TEST_PACKAGES=(
  python3 python3-grpcio python3-protobuf
  sqlite3 time
  # The PostgreSQL backend is tested against a real server the tests start (initdb, pg_ctl).
  postgresql
  # Claim reports are tested in a real browser; the test decodes its PNGs with libpng.
  chromium fonts-dejavu-core libpng-dev
  clang-format  # scripts/check-format.sh, run by CI
  # Debian's sequential OpenBLAS, for one regression test (tests/CMakeLists.txt);
  # update-alternatives keeps the threaded build, of higher priority, the default.
  libopenblas0-serial
)
# buf (npm @bufbuild/buf) is the third-party gRPC client the reflection tests
# use; Debian's npm brings Node.js when the machine has neither.
command -v npm >/dev/null 2>&1 || TEST_PACKAGES+=(npm)
BUF_VERSION=1.76.0
if [ "${1:-}" = "--build" ]; then
  PACKAGES=("${BUILD_PACKAGES[@]}")
else
  PACKAGES=("${BUILD_PACKAGES[@]}" "${TEST_PACKAGES[@]}")
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
else
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if [ "${1:-}" != "--build" ] && ! buf --version 2>/dev/null | grep -qx "$BUF_VERSION"; then
  echo "install-deps: installing buf $BUF_VERSION (npm @bufbuild/buf)"
  $SUDO npm install -g --no-fund --no-audit "@bufbuild/buf@$BUF_VERSION" >/dev/null
fi
# The Kubernetes manifest check's npm packages (tests/deploy/package-lock.json).
deploy_checks="$(dirname "$0")/../tests/deploy"
if [ "${1:-}" != "--build" ] && [ -f "$deploy_checks/package-lock.json" ] &&
   [ ! -d "$deploy_checks/node_modules/kubernetes-models" ]; then
  echo "install-deps: installing the manifest check's npm packages"
  npm ci --prefix "$deploy_checks" --no-fund --no-audit >/dev/null
fi
