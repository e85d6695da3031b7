#!/usr/bin/env bash
# CI sanitizer jobs of the gRPC service (issue 6). Called by .ci/run through
# tools/scripts/test.sh when CI=true; runnable by hand.
#
#   asan  build-asan/: clang, ASan + UBSan (-O1, line tables), plus libFuzzer
#         coverage instrumentation (-fsanitize=fuzzer-no-link) so that the fuzz
#         job reuses this build; runs the service tests with ctest
#   tsan  build-tsan/: clang, ThreadSanitizer (-O1, line tables): the same tests
#   fuzz  tools/scripts/fuzz_service.sh for a bounded time (default 60 s) on
#         server/service/fuzz_session.cc; in build-asan/ when the asan job ran
#         (nothing is compiled twice), else in build-fuzz/
# Only the targets the service tests need are built (their dependencies - the
# server, the client, the test plugins - come along), never the whole tree.
#
#   tools/scripts/ci_sanitizers.sh [--jobs asan,tsan,fuzz] [--fuzz-seconds 60]
#                                  [--integration-only] [--parallel N] [--summary FILE]
#
# Service tests = the test executables named service_*_test, client_*_test,
# loadbalancer_test and health_probe_test (found with `ninja -t targets`, so
# new ones join automatically), except *e2e* ones (label e2e, not run here).
# That includes service_security_test (tests/security: the issue-17 probes
# against the real nerfvins-server, which is then built with the same
# sanitizer, so the probes run under ASan / TSan end to end).
# ctest names each GoogleTest case "<executable>.Suite.Name" (older trees:
# "Suite.Name"), so the script runs
#   ctest -R '^(exe1|...|Suite1|...)\.' -L 'integration|unit' -LE slow
# (--integration-only: -L integration). The unit tests are included: the
# session state machine's threads are unit-tested (service_session_test),
# which is where ThreadSanitizer earns its keep.
#
# Without clang++ the asan and tsan jobs fall back to g++ with the Asan / Tsan
# build types of the top-level CMakeLists.txt and the fuzz job is SKIPPED
# (loudly). Build flags are given as the build types CiAsan / CiTsan on the
# cmake command line, so the top-level CMakeLists.txt is not involved.
# Sanitizer reports inside uninstrumented Debian libraries are suppressed by
# library (LeakSanitizer: c-ares; ThreadSanitizer: gRPC, Abseil, GDAL), see
# below; nothing of ours is suppressed.
#
# Environment: NERFVINS_JOBS (parallel compiles and tests, default 2),
# NERFVINS_CI_BUILD_ROOT (where build-asan/, build-tsan/, build-fuzz/ go;
# default the repository root), NERFVINS_CI_NICE (nice level of the builds,
# default 0).
# Exit: 0 when every job that ran passed, 1 when one failed, 2 bad arguments.
# Prints the wall time of each job and a summary (also to --summary FILE).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD_ROOT="${NERFVINS_CI_BUILD_ROOT:-$ROOT}"
JOBS_LIST="asan,tsan,fuzz"
FUZZ_SECONDS=60
LABELS="integration|unit"
PARALLEL="${NERFVINS_JOBS:-2}"
NICE="${NERFVINS_CI_NICE:-0}"
SUMMARY_FILE=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --jobs) JOBS_LIST="${2:-}"; shift ;;
    --fuzz-seconds) FUZZ_SECONDS="${2:-}"; shift ;;
    --integration-only) LABELS="integration" ;;
    --parallel) PARALLEL="${2:-}"; shift ;;
    --summary) SUMMARY_FILE="${2:-}"; shift ;;
    -h|--help) sed -n '2,39p' "$0"; exit 0 ;;
    *) echo "ci_sanitizers.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ "$FUZZ_SECONDS" =~ ^[0-9]+$ ]] || { echo "ci_sanitizers.sh: --fuzz-seconds must be a number" >&2; exit 2; }
[[ "$PARALLEL" =~ ^[1-9][0-9]*$ ]] || { echo "ci_sanitizers.sh: --parallel must be >= 1" >&2; exit 2; }
[[ "$NICE" =~ ^[0-9]+$ ]] || { echo "ci_sanitizers.sh: NERFVINS_CI_NICE must be 0..19" >&2; exit 2; }
for j in ${JOBS_LIST//,/ }; do
  [[ "$j" == asan || "$j" == tsan || "$j" == fuzz ]] || { echo "ci_sanitizers.sh: unknown job '$j'" >&2; exit 2; }
done

HAVE_CLANG=0
command -v clang++ >/dev/null && command -v clang >/dev/null && HAVE_CLANG=1

# The service test executables of a configured build folder.
TEST_TARGET_RE='^(service_[a-z0-9_]+_test|client_[a-z0-9_]+_test|loadbalancer_test|health_probe_test): phony'

# Compile flags of the CI build types (clang). Line tables are enough for the
# sanitizers' stack traces and compile much faster than full -g.
SAN_COMMON="-O1 -gline-tables-only -fno-omit-frame-pointer"
# The plugins are MODULE libraries linked with -Wl,--no-undefined, and clang
# puts its static sanitizer runtime into executables only, so every target
# links the shared runtime (-shared-libsan: one runtime for the executable and
# the plugins it dlopens), found through an rpath to clang's runtime folder.
ASAN_COMPILE="$SAN_COMMON -fsanitize=address,undefined -fno-sanitize-recover=undefined -fsanitize=fuzzer-no-link -fsanitize-coverage-ignorelist=$ROOT/tools/scripts/fuzz_coverage_ignorelist.txt"
TSAN_COMPILE="$SAN_COMMON -fsanitize=thread"
# TSan: clang 14's shared TSan runtime crashes at start-up (x86-64, Debian
# 12), so TSan keeps the static runtime in the executables and the plugins
# leave the __tsan_* symbols undefined, resolved from the executable when it
# dlopens them (clang exports the runtime from sanitized executables):
# -Wl,-z,undefs at the very end of every link line (CMAKE_CXX_STANDARD_LIBRARIES)
# overrides the plugins' -Wl,--no-undefined in this build folder only.
if [[ $HAVE_CLANG -eq 1 ]]; then
  SANLIB_DIR="$(dirname "$(clang++ -print-file-name=libclang_rt.asan-x86_64.so)")"
  ASAN_LINK="-fsanitize=address,undefined -shared-libsan -Wl,-rpath,$SANLIB_DIR"
  TSAN_LINK="-fsanitize=thread"
  TSAN_STD_LIBS="-Wl,-z,undefs"
fi

# Sanitizer behaviour: stop at the first report, readable stacks; a report is a failure.
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=0:detect_stack_use_after_return=0:strict_string_checks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
# Leaks inside uninstrumented Debian libraries that our code cannot free:
#   libcares.so  c-ares 1.18 (gRPC's DNS resolver) leaks ~10 bytes per channel
#                that resolves a host name (seen in Tls.HandshakeWithTestCertificate,
#                which connects to "localhost").
# Only these library frames are suppressed; a leak allocated in our code still fails.
LSAN_SUPP="$(mktemp)"
TSAN_SUPP="$(mktemp)"
trap 'rm -f "$LSAN_SUPP" "$TSAN_SUPP"' EXIT
printf '%s\n' "leak:libcares.so" >"$LSAN_SUPP"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$LSAN_SUPP:print_suppressions=0}"
# ThreadSanitizer cannot see the synchronization inside uninstrumented Debian
# libraries. gRPC 1.51 and Abseil (absl::Mutex locks with futexes, not
# pthreads) hand data between gRPC's threads in ways it reports as races
# (epoll_wait on gRPC's fds, allocations freed by its executor, absl's
# GraphCycles, the status string read back in grpcpp's inline call_op_set.h;
# OpenSSL objects of gRPC's TLS freed on its threads); OpenCV's imgcodecs
# builds its codec registry lazily under its own lock, so the first
# imencode/imdecode on two threads looks like a race; GDAL (under imgcodecs)
# takes its two global CPL mutexes in both orders. A report is suppressed
# when a frame of either access stack lies in one of these libraries (or in
# gRPC's headers); a race between two of our threads in our own code still
# fails the job. A "thread leak" whose thread gRPC created (libgpr's
# grpc_core::Thread, e.g. its resolver executor, finished but not joined when
# a short-lived client such as nerfvins-health-probe exits after a refused
# connection) is gRPC's; a thread of ours that leaks has no libgpr frame.
printf '%s\n' "race:libgrpc.so" "race:libgrpc++.so" "race:libgpr.so" "race:libabsl_" \
  "race:/usr/include/grpcpp/" "race:libssl.so" "race:libcrypto.so" "race:libopencv_imgcodecs.so" \
  "deadlock:libgdal.so" "thread:libgpr.so" >"$TSAN_SUPP"
TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:history_size=4}"
export TSAN_OPTIONS="$TSAN_OPTIONS:suppressions=$TSAN_SUPP"

declare -a SUMMARY=()
FAILED=0
ASAN_DIR_READY=0
now() { date +%s; }
log() { echo "[ci_sanitizers] $*"; }
run_nice() { if [[ "$NICE" -gt 0 ]]; then nice -n "$NICE" "$@"; else "$@"; fi; }

configure() {  # configure asan|tsan DIR
  local job="$1" dir="$2" args
  args=(-S "$ROOT" -B "$dir" -G Ninja -DNERFVINS_BUILD_TESTS=ON -DNERFVINS_BUILD_BENCH=OFF)
  if [[ $HAVE_CLANG -eq 1 ]]; then
    local type compile link
    case "$job" in
      asan) type=CiAsan compile="$ASAN_COMPILE" link="$ASAN_LINK"
            args+=(-DNERFVINS_BUILD_FUZZERS=ON) ;;
      tsan) type=CiTsan compile="$TSAN_COMPILE" link="$TSAN_LINK"
            args+=("-DCMAKE_CXX_STANDARD_LIBRARIES=$TSAN_STD_LIBS" "-DCMAKE_C_STANDARD_LIBRARIES=$TSAN_STD_LIBS") ;;
    esac
    local T="${type^^}"
    args+=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE="$type"
           "-DCMAKE_C_FLAGS_$T=$compile" "-DCMAKE_CXX_FLAGS_$T=$compile"
           "-DCMAKE_EXE_LINKER_FLAGS_$T=$link" "-DCMAKE_SHARED_LINKER_FLAGS_$T=$link"
           "-DCMAKE_MODULE_LINKER_FLAGS_$T=$link")
  else
    case "$job" in asan) args+=(-DCMAKE_BUILD_TYPE=Asan) ;; tsan) args+=(-DCMAKE_BUILD_TYPE=Tsan) ;; esac
  fi
  mkdir -p "$dir"
  if ! cmake "${args[@]}" >"$dir/ci-configure.log" 2>&1; then
    cat "$dir/ci-configure.log"
    return 1
  fi
}

sanitizer_job() {  # sanitizer_job asan|tsan
  local job="$1" dir t0 t1 t2
  dir="$BUILD_ROOT/build-$job"
  t0=$(now)
  if [[ $HAVE_CLANG -eq 1 ]]; then
    log "== $job: configuring $dir (clang, CMAKE_BUILD_TYPE=Ci${job^})"
  else
    log "== $job: clang++ not found: g++ with CMAKE_BUILD_TYPE=${job^} in $dir"
  fi
  if ! configure "$job" "$dir"; then
    SUMMARY+=("$job: FAILED (configure) after $(( $(now) - t0 )) s")
    return 1
  fi
  local targets all_targets
  all_targets="$(ninja -C "$dir" -t targets all)"
  mapfile -t targets < <(grep -E "$TEST_TARGET_RE" <<<"$all_targets" | cut -d: -f1 | grep -v e2e | sort -u)
  if [[ ${#targets[@]} -eq 0 ]]; then
    log "$job: no service test targets found"
    SUMMARY+=("$job: FAILED (no service test targets)")
    return 1
  fi
  # The asan build also builds the fuzz target, for the fuzz job.
  local extra=()
  # (grep on a variable: `ninja ... | grep -q` fails under pipefail when grep
  # exits before ninja has written everything.)
  if [[ "$job" == asan ]] && grep -q '^fuzz_service_session: phony' <<<"$all_targets"; then
    extra=(fuzz_service_session)
  fi
  log "$job: building ${#targets[@]} test targets ${extra[*]} with $PARALLEL jobs: ${targets[*]}"
  # Keep going past a broken target: the others still build and run, and the
  # job fails at the end.
  local build_rc=0
  run_nice ninja -C "$dir" -k 0 -j"$PARALLEL" "${targets[@]}" "${extra[@]}" 2>&1 | tee "$dir/ci-build.log"
  [[ ${PIPESTATUS[0]} -eq 0 ]] || build_rc=1
  t1=$(now)
  local missing=()
  for t in "${targets[@]}"; do [[ -x "$dir/bin/$t" ]] || missing+=("$t"); done
  [[ ${#missing[@]} -eq 0 ]] || log "$job: NOT BUILT: ${missing[*]}"
  if [[ "$job" == asan && ${#extra[@]} -gt 0 && $build_rc -eq 0 ]]; then ASAN_DIR_READY=1; fi
  # The suites of those executables -> the ctest regex.
  local suites=() t s
  for t in "${targets[@]}"; do
    [[ -x "$dir/bin/$t" ]] || continue
    while IFS= read -r s; do suites+=("$s"); done < <("$dir/bin/$t" --gtest_list_tests 2>/dev/null |
      grep -E '^[A-Za-z_][A-Za-z0-9_/]*\.' | sed -E 's/\..*$//')
  done
  mapfile -t suites < <(printf '%s\n' "${suites[@]}" | sort -u)
  if [[ ${#suites[@]} -eq 0 ]]; then
    SUMMARY+=("$job: FAILED (no test suites listed)")
    return 1
  fi
  # ctest names are "<executable>.<Suite>.<Name>" (TEST_PREFIX of
  # nerfvins_add_test) or, in older trees, "<Suite>.<Name>": match either.
  local built=()
  for t in "${targets[@]}"; do [[ -x "$dir/bin/$t" ]] && built+=("$t"); done
  local regex
  regex="^($(IFS='|'; echo "${built[*]}|${suites[*]}"))\\."
  log "$job: ctest -L '$LABELS' -LE slow -R '$regex'"
  local rc=$build_rc
  # (The full log in ci-ctest.log; on the console without the "Start" lines.)
  ctest --test-dir "$dir" --output-on-failure -j "$PARALLEL" -L "$LABELS" -LE slow -R "$regex" \
    --timeout 600 2>&1 | tee "$dir/ci-ctest.log" | grep --line-buffered -vE '^ *Start '
  [[ ${PIPESTATUS[0]} -eq 0 ]] || rc=1
  grep -qE '^100% tests passed' "$dir/ci-ctest.log" || rc=1
  local counts
  counts="$(grep -E 'tests passed|tests failed' "$dir/ci-ctest.log" | tail -n1)"
  t2=$(now)
  local times="build $((t1 - t0)) s, tests $((t2 - t1)) s, total $((t2 - t0)) s ($counts)"
  if [[ $rc -eq 0 ]]; then
    SUMMARY+=("$job: ok     $times")
  elif [[ ${#missing[@]} -gt 0 ]]; then
    SUMMARY+=("$job: FAILED $times; not built: ${missing[*]}")
  else
    SUMMARY+=("$job: FAILED $times")
  fi
  return $rc
}

fuzz_job() {
  local t0 dir reuse=()
  t0=$(now)
  if [[ $HAVE_CLANG -eq 0 ]]; then
    log "SKIPPED fuzz: clang++ is not installed (apt-get install clang libclang-rt-14-dev)"
    SUMMARY+=("fuzz: SKIPPED (no clang++)")
    return 0
  fi
  if [[ ! -x "$ROOT/tools/scripts/fuzz_service.sh" ]]; then
    log "fuzz: tools/scripts/fuzz_service.sh is missing or not executable"
    SUMMARY+=("fuzz: FAILED (no tools/scripts/fuzz_service.sh)")
    return 1
  fi
  if [[ $ASAN_DIR_READY -eq 1 ]]; then
    dir="$BUILD_ROOT/build-asan"
    reuse=(--no-configure)
  else
    dir="$BUILD_ROOT/build-fuzz"
  fi
  log "== fuzz: tools/scripts/fuzz_service.sh ${reuse[*]} $FUZZ_SECONDS (in $dir)"
  local rc=0
  BUILD_DIR="$dir" JOBS="$PARALLEL" run_nice "$ROOT/tools/scripts/fuzz_service.sh" "${reuse[@]}" "$FUZZ_SECONDS" ||
    rc=$?
  if [[ $rc -eq 0 ]]; then
    SUMMARY+=("fuzz: ok     total $(( $(now) - t0 )) s (${FUZZ_SECONDS} s of fuzzing)")
  else
    SUMMARY+=("fuzz: FAILED (exit $rc) after $(( $(now) - t0 )) s; artifacts in $dir/fuzz-artifacts/")
  fi
  return $rc
}

T_START=$(now)
log "jobs: $JOBS_LIST; build root $BUILD_ROOT; $PARALLEL parallel; load average $(cut -d' ' -f1-3 /proc/loadavg)"
for j in ${JOBS_LIST//,/ }; do
  case "$j" in
    asan|tsan) sanitizer_job "$j" || FAILED=1 ;;
    fuzz) fuzz_job || FAILED=1 ;;
  esac
done
SUMMARY+=("all: $(( $(now) - T_START )) s (load average at the end: $(cut -d' ' -f1-3 /proc/loadavg))")
echo
log "summary:"
printf '  %s\n' "${SUMMARY[@]}"
if [[ -n "$SUMMARY_FILE" ]]; then printf '%s\n' "${SUMMARY[@]}" >"$SUMMARY_FILE"; fi
exit $FAILED
