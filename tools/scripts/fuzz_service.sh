#!/usr/bin/env bash
# Builds the libFuzzer target of the session state machine
# (server/service/fuzz_session.cc) with clang in its own build folder and runs
# it for a bounded time.
#
#   tools/scripts/fuzz_service.sh [--no-configure] [SECONDS] [extra libFuzzer flags...]
#
# --no-configure  BUILD_DIR is already configured with clang, the fuzzer
#                 instrumentation and -DNERFVINS_BUILD_FUZZERS=ON (the asan job
#                 of tools/scripts/ci_sanitizers.sh does that), so only
#                 fuzz_service_session is (re)built there
# Environment: BUILD_DIR (default build-fuzz), JOBS (default 2).
# Crashes and slow inputs are written to $BUILD_DIR/fuzz-artifacts/; the
# corpus is kept in $BUILD_DIR/fuzz-corpus/ (seeded with valid streams).
# Exit: 0 no crash within the time; libFuzzer's code (non-zero) on a crash,
# leak, timeout or out-of-memory; 2 bad arguments or no clang.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
CONFIGURE=1
if [[ "${1:-}" == "--no-configure" ]]; then
  CONFIGURE=0
  shift
fi
case "${1:-}" in -h|--help) sed -n '2,16p' "$0"; exit 0 ;; esac
SECONDS_TO_RUN="${1:-60}"
shift || true
[[ "$SECONDS_TO_RUN" =~ ^[0-9]+$ ]] || { echo "fuzz_service.sh: SECONDS must be a number, got '$SECONDS_TO_RUN'" >&2; exit 2; }
BUILD_DIR="${BUILD_DIR:-$ROOT/build-fuzz}"
JOBS="${JOBS:-2}"
# Coverage instrumentation + sanitizers for every library the target links;
# the target itself links with -fsanitize=fuzzer (server/service/CMakeLists.txt).
# The same build type and flags as the asan job of ci_sanitizers.sh (keep
# them equal), so either script can configure a folder the other one reuses.
# (The shared sanitizer runtime, because the plugins are linked with
# -Wl,--no-undefined; see ci_sanitizers.sh.)
SAN_COMPILE="-O1 -gline-tables-only -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined -fsanitize=fuzzer-no-link -fsanitize-coverage-ignorelist=$ROOT/tools/scripts/fuzz_coverage_ignorelist.txt"

if ! command -v clang++ >/dev/null; then
  echo "fuzz_service.sh: clang++ not found (apt-get install clang libclang-rt-14-dev)" >&2
  exit 2
fi
SANLIB_DIR="$(dirname "$(clang++ -print-file-name=libclang_rt.asan-x86_64.so)")"
SAN_LINK="-fsanitize=address,undefined -shared-libsan -Wl,-rpath,$SANLIB_DIR"

if [[ $CONFIGURE -eq 1 ]]; then
  echo "== configuring $BUILD_DIR with clang (CMAKE_BUILD_TYPE=CiAsan)"
  cmake -S "$ROOT" -B "$BUILD_DIR" -G Ninja \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=CiAsan \
    "-DCMAKE_C_FLAGS_CIASAN=$SAN_COMPILE" "-DCMAKE_CXX_FLAGS_CIASAN=$SAN_COMPILE" \
    "-DCMAKE_EXE_LINKER_FLAGS_CIASAN=$SAN_LINK" "-DCMAKE_SHARED_LINKER_FLAGS_CIASAN=$SAN_LINK" \
    "-DCMAKE_MODULE_LINKER_FLAGS_CIASAN=$SAN_LINK" \
    -DNERFVINS_BUILD_TESTS=ON -DNERFVINS_BUILD_FUZZERS=ON -DNERFVINS_BUILD_BENCH=OFF >/dev/null
elif [[ ! -f "$BUILD_DIR/build.ninja" ]]; then
  echo "fuzz_service.sh: --no-configure but $BUILD_DIR is not a configured build folder" >&2
  exit 2
fi
echo "== building fuzz_service_session in $BUILD_DIR"
ninja -C "$BUILD_DIR" -j"$JOBS" fuzz_service_session

CORPUS="$BUILD_DIR/fuzz-corpus"
ARTIFACTS="$BUILD_DIR/fuzz-artifacts"
mkdir -p "$CORPUS" "$ARTIFACTS"
FUZZER="$BUILD_DIR/bin/fuzz_service_session"
# -fsanitize=fuzzer puts libstdc++ before the shared ASan runtime in the
# executable's library list; preloading the runtime puts it first, as ASan
# requires (only the fuzzer process sees this; it starts no children).
if ldd "$FUZZER" | grep 'libclang_rt.asan' >/dev/null; then
  export LD_PRELOAD="$SANLIB_DIR/libclang_rt.asan-x86_64.so${LD_PRELOAD:+:$LD_PRELOAD}"
fi
if [ -z "$(ls -A "$CORPUS")" ]; then
  echo "== writing the seed corpus"
  NV_FUZZ_WRITE_SEEDS="$CORPUS" "$FUZZER" -runs=0 "$CORPUS" >/dev/null 2>&1 || true
  [ -n "$(ls -A "$CORPUS")" ] || echo "fuzz_service.sh: warning: no seeds were written; fuzzing from scratch" >&2
fi
LOG="$BUILD_DIR/fuzz.log"
echo "== fuzzing for ${SECONDS_TO_RUN} s ($(ls "$CORPUS" | wc -l) corpus files); full log in $LOG"
# The decoders' own complaints about the fuzzer's inputs (libprotobuf's UTF-8
# check, libpng) are expected and stay in the log only.
set +e
"$FUZZER" -max_total_time="$SECONDS_TO_RUN" -timeout=20 -rss_limit_mb=4096 \
  -artifact_prefix="$ARTIFACTS/" -print_final_stats=1 "$@" "$CORPUS" 2>&1 | tee "$LOG" |
  grep --line-buffered -vE '^\[libprotobuf (ERROR|WARNING)|^libpng (error|warning)|^Corrupt JPEG|^Premature end of JPEG'
rc=${PIPESTATUS[0]}
set -e
if [[ $rc -ne 0 ]]; then
  echo "fuzz_service.sh: the fuzzer failed (exit $rc); inputs in $ARTIFACTS/, log in $LOG" >&2
fi
exit "$rc"
