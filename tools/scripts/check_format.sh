#!/usr/bin/env bash
# Checks that every tracked C/C++ file matches the project's .clang-format
# (Debian 12's clang-format 14). Exit 1 and a list of the files that do not.
#   tools/scripts/check_format.sh          check
#   tools/scripts/check_format.sh --fix    format them in place
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
FIX=0
case "${1:-}" in
  --fix) FIX=1 ;;
  -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
  "") ;;
  *) echo "check_format.sh: unknown argument '$1'" >&2; exit 2 ;;
esac
CLANG_FORMAT="${CLANG_FORMAT:-clang-format}"
if ! command -v "$CLANG_FORMAT" >/dev/null; then
  echo "check_format.sh: $CLANG_FORMAT not found (apt-get install clang-format)" >&2
  exit 2
fi
cd "$ROOT"
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files -co --exclude-standard '*.cc' '*.h' '*.hpp' '*.cpp' '*.cu')
else
  mapfile -t files < <(find . -path ./build -prune -o \( -name '*.cc' -o -name '*.h' -o -name '*.hpp' -o -name '*.cpp' -o -name '*.cu' \) -print)
fi
if [[ $FIX -eq 1 ]]; then
  printf '%s\0' "${files[@]}" | xargs -0 "$CLANG_FORMAT" -i
  echo "formatted ${#files[@]} files"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  [[ -f "$f" ]] || continue
  if ! "$CLANG_FORMAT" --dry-run --Werror "$f" >/dev/null 2>&1; then bad+=("$f"); fi
done
if [[ ${#bad[@]} -gt 0 ]]; then
  echo "check_format.sh: ${#bad[@]} of ${#files[@]} files do not match .clang-format:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "fix with: tools/scripts/check_format.sh --fix" >&2
  exit 1
fi
echo "check_format.sh: all ${#files[@]} files match .clang-format"
