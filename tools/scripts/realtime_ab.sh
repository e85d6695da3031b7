#!/usr/bin/env bash
# The real-time cost of map updates, measured side by side: for each dataset
# and round, nerfvins-run VIO only (ar_table.yaml) and then with map updates
# on the worker thread (ar_table_map.yaml --map MAP), and the change of the
# VIO thread's median wall ms per image (the `vio_thread` row of the run's
# report). Interleaving the pairs keeps slow drifts of a shared machine out
# of the comparison; the last line gives the median change over all pairs.
#
#   tools/scripts/realtime_ab.sh --map MAP --dataset DIR [--dataset DIR ...]
#                                [--rounds N] [--out DIR]
# Environment: NERFVINS_BUILD_DIR (default build/).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BIN="${NERFVINS_BUILD_DIR:-$ROOT/build}/bin"
MAP="" ROUNDS=3 OUT="${TMPDIR:-/tmp}/nerfvins_realtime_ab"
DATASETS=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --map) MAP="$2"; shift ;;
    --dataset) DATASETS+=("$2"); shift ;;
    --rounds) ROUNDS="$2"; shift ;;
    --out) OUT="$2"; shift ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "realtime_ab.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ -n "$MAP" && ${#DATASETS[@]} -gt 0 ]] || { echo "realtime_ab.sh: --map and --dataset are required (see --help)" >&2; exit 2; }
[[ "$ROUNDS" =~ ^[1-9][0-9]*$ ]] || { echo "realtime_ab.sh: --rounds must be a positive integer, got '$ROUNDS'" >&2; exit 2; }
[[ -x "$BIN/nerfvins-run" ]] || { echo "realtime_ab.sh: $BIN/nerfvins-run is missing (build first)" >&2; exit 2; }
mkdir -p "$OUT"

# The median of the wall-time `vio_thread` row of a nerfvins-run report.
vio_ms() { awk '/^wall time per image/ {w=1} /^cpu/ {w=0} w && $1=="vio_thread" {print $2; exit}' "$1"; }

changes=()
printf '%-28s %5s %10s %10s %8s %6s\n' dataset round "vio ms" "map ms" change load
for r in $(seq 1 "$ROUNDS"); do
  for d in "${DATASETS[@]}"; do
    name=$(basename "$d")
    for mode in vio map; do
      log="$OUT/${mode}_${name}_$r.log"
      if [[ $mode == vio ]]; then
        args=(--config "$ROOT/config/estimator/ar_table.yaml")
      else
        args=(--config "$ROOT/config/estimator/ar_table_map.yaml" --map "$MAP")
      fi
      "$BIN/nerfvins-run" --dataset "$d" "${args[@]}" --init gt --out "$OUT/${mode}_${name}_$r.txt" \
        --progress-every 0 > "$log" 2>&1 || { echo "realtime_ab.sh: nerfvins-run failed, see $log" >&2; exit 1; }
    done
    a=$(vio_ms "$OUT/vio_${name}_$r.log"); b=$(vio_ms "$OUT/map_${name}_$r.log")
    [[ -n "$a" && -n "$b" ]] || { echo "realtime_ab.sh: no vio_thread row in $OUT/*_${name}_$r.log" >&2; exit 1; }
    c=$(awk -v a="$a" -v b="$b" 'BEGIN {printf "%+.1f", 100 * (b / a - 1)}')
    changes+=("$c")
    printf '%-28s %5d %10s %10s %7s%% %6s\n' "$name" "$r" "$a" "$b" "$c" "$(cut -d' ' -f1 /proc/loadavg)"
  done
done
median=$(printf '%s\n' "${changes[@]}" | sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2}')
echo "median change of the VIO thread's median ms over ${#changes[@]} pairs: ${median} % (logs in $OUT)"
