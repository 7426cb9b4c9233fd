#!/usr/bin/env bash
# Installs every Debian 12 package pointmark needs to build, test and benchmark.
# Idempotent: packages already present are skipped by apt.
set -euo pipefail
PACKAGES=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libeigen3-dev libspectra-dev libnanoflann-dev libopenblas-dev
  libssl-dev libsqlite3-dev zlib1g-dev liblzf-dev
  libspdlog-dev libfmt-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-grpcio python3-protobuf
  sqlite3 time
  # Claim reports are tested in a real browser; the test decodes its PNGs with libpng.
  chromium fonts-dejavu-core libpng-dev
  clang-format  # scripts/check-format.sh, run by CI
  # Debian's sequential OpenBLAS, for one regression test (tests/CMakeLists.txt);
  # update-alternatives keeps the threaded build, of higher priority, the default.
  libopenblas0-serial
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
