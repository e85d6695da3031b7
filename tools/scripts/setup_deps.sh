#!/usr/bin/env bash
# Installs the Debian 12 packages the build needs, only those missing
# (idempotent), then configures and builds into build/ (or $NERFVINS_BUILD_DIR).
#   tools/scripts/setup_deps.sh [--no-build] [--build-type Release|Asan|Tsan] [--target T]
#   --target T: build only T (e.g. nerfvins_apps: the tools and plugins, no tests).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD_DIR="${NERFVINS_BUILD_DIR:-$ROOT/build}"
BUILD_TYPE="Release"
DO_BUILD=1
TARGET=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) DO_BUILD=0 ;;
    --build-type) BUILD_TYPE="$2"; shift ;;
    --target) TARGET="$2"; shift ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "setup_deps.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache git
  libeigen3-dev libopencv-dev libopencv-contrib-dev
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc
  libspdlog-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang clang-format libclang-rt-14-dev openssl nginx-light docker-compose
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  echo "[setup] installing missing packages: ${missing[*]}" >&2
  SUDO=""
  [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
else
  echo "[setup] all ${#PACKAGES[@]} packages present" >&2
fi

if [[ $DO_BUILD -eq 1 ]]; then
  JOBS="${NERFVINS_JOBS:-$(nproc)}"
  echo "[setup] building ($BUILD_TYPE) in $BUILD_DIR with $JOBS jobs" >&2
  cmake -S "$ROOT" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" >/dev/null
  if [[ -n "$TARGET" ]]; then
    cmake --build "$BUILD_DIR" -j "$JOBS" --target "$TARGET"
  else
    cmake --build "$BUILD_DIR" -j "$JOBS"
  fi
fi
