#!/usr/bin/env bash
# The README's test command: installs missing packages, builds, runs the tests.
#   tools/scripts/test.sh            all tests except those labelled "slow"
#   tools/scripts/test.sh --full     also the slow accuracy runs
#   tools/scripts/test.sh -R regex   pass extra arguments through to ctest
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD_DIR="${NERFVINS_BUILD_DIR:-$ROOT/build}"
FULL=0
CTEST_ARGS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --full) FULL=1 ;;
    -h|--help) sed -n '2,5p' "$0"; exit 0 ;;
    *) CTEST_ARGS+=("$1") ;;
  esac
  shift
done
"$ROOT/tools/scripts/setup_deps.sh"
cd "$BUILD_DIR"
JOBS="${NERFVINS_JOBS:-$(nproc)}"
LABEL_ARGS=()
[[ $FULL -eq 0 ]] && LABEL_ARGS=(-LE slow)
ctest --output-on-failure -j "$JOBS" "${LABEL_ARGS[@]}" "${CTEST_ARGS[@]}"
if [[ "${CI:-}" == "true" ]]; then "$ROOT/tools/scripts/ci_sanitizers.sh" --summary "$BUILD_DIR/ci-sanitizers-summary.txt"; fi  # CI HOOK (issue 6, h12): ASan+UBSan, TSan and fuzz jobs of the service
