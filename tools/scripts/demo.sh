#!/usr/bin/env bash
# The README's demo command: installs missing packages, builds, then runs the
# whole system once on the simulated AR-table world (by default the realistic
# d455 world: sensor noise, blur, auto-exposure, IMU and calibration errors; the
# estimator gets the perturbed Kalibr files the sim writes, as a user has them):
#   1. simulates a mapping run (ar_table_01) and a localization run (ar_table_02), cropped;
#   2. builds a NeRF map of the mapping run with the renderer_nerf `demo` preset;
#   3. starts nerfvins-server on loopback (config/server.yaml, maps from step 2);
#   4. streams the localization run through `nerfvins-client stream`, VIO only and
#      then as a map session (NeRF-VINS), both starting from the ground-truth state
#      (--init gt, an evaluation setting: sessions cannot yet find themselves in the map);
#   5. prints the ATE of both, the map-update rate reached, and writes trajectory plots;
#   6. shuts the server down (SIGTERM, drained).
# Everything goes under one output folder, named at the end.
#
#   tools/scripts/demo.sh [--out DIR] [--no-build] [--map-seconds S] [--loc-seconds S]
#                         [--realism d455|clean]
#   --realism clean: the ideal sensors of the earlier demo (presets ar_table, ar_table_map);
#   d455 (default) uses the presets ar_table_d455 and ar_table_map_d455.
#
# Needs the shared data (trajectories + D455 calibration) at $NERFVINS_SHARED_DIR
# (default: ../shared next to the repository).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
BUILD_DIR="${NERFVINS_BUILD_DIR:-$ROOT/build}"
OUT="$ROOT/out/demo"
DO_BUILD=1
MAP_START=0
MAP_SECONDS=45
LOC_START=10
LOC_SECONDS=30
REALISM=d455
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) OUT="$2"; shift ;;
    --no-build) DO_BUILD=0 ;;
    --map-seconds) MAP_SECONDS="$2"; shift ;;
    --loc-seconds) LOC_SECONDS="$2"; shift ;;
    --realism) REALISM="$2"; shift ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *) echo "demo.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
case "$REALISM" in
  d455) VIO_PRESET=ar_table_d455; MAP_PRESET=ar_table_map_d455 ;;
  clean) VIO_PRESET=ar_table; MAP_PRESET=ar_table_map ;;
  *) echo "demo.sh: --realism must be d455 or clean, got '$REALISM'" >&2; exit 2 ;;
esac
SHARED="${NERFVINS_SHARED_DIR:-$ROOT/../shared}"
SHARED="$(cd "$SHARED" 2>/dev/null && pwd || echo "$SHARED")"
mkdir -p "$OUT/logs"
OUT="$(cd "$OUT" && pwd)"
LOGS="$OUT/logs"
T0=$(date +%s)
SERVER_PID=""

elapsed() { echo $(( $(date +%s) - T0 )); }
say() { printf '[demo %4ss] %s\n' "$(elapsed)" "$*"; }
fail() {
  # $1 step, $2 why, $3 log
  echo "" >&2
  echo "[demo] FAILED at step '$1': $2" >&2
  [[ -n "${3:-}" ]] && { echo "[demo] log: $3 (last lines below)" >&2; tail -n 15 "$3" >&2 || true; }
  exit 1
}
cleanup() {
  if [[ -n "$SERVER_PID" ]] && kill -0 "$SERVER_PID" 2>/dev/null; then
    kill -TERM "$SERVER_PID" 2>/dev/null || true
    wait "$SERVER_PID" 2>/dev/null || true
  fi
}
trap cleanup EXIT

# ---- 0. packages and build ---------------------------------------------------------
if [[ $DO_BUILD -eq 1 ]]; then
  # Only the shipped tools and plugins (target nerfvins_apps): the tests are
  # built by tools/scripts/test.sh, into the same folder.
  say "step 0/6: packages + build of the tools and plugins (tools/scripts/setup_deps.sh, log $LOGS/build.log)"
  NERFVINS_BUILD_DIR="$BUILD_DIR" "$ROOT/tools/scripts/setup_deps.sh" --target nerfvins_apps > "$LOGS/build.log" 2>&1 ||
    fail "build" "setup_deps.sh failed" "$LOGS/build.log"
fi
BIN="$BUILD_DIR/bin"
for exe in nerfvins-sim nerfvins-map nerfvins-server nerfvins-client nerfvins-eval; do
  [[ -x "$BIN/$exe" ]] || fail "build" "$BIN/$exe is missing (build first, or drop --no-build)"
done
for f in data/trajectories/ar_table_01.txt data/trajectories/ar_table_02.txt \
         data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml; do
  [[ -f "$SHARED/$f" ]] || fail "data" "missing $SHARED/$f (set NERFVINS_SHARED_DIR to the shared data folder)"
done
T_BUILT=$(date +%s)

# ---- 1. simulate -----------------------------------------------------------------------
say "step 1/6: simulating ar_table_01 (${MAP_SECONDS} s, mapping) and ar_table_02 (${LOC_SECONDS} s from ${LOC_START} s, localization), world $REALISM"
"$BIN/nerfvins-sim" --trajectory "$SHARED/data/trajectories/ar_table_01.txt" --out "$OUT/data/map01" \
  --realism "$REALISM" --start "$MAP_START" --duration "$MAP_SECONDS" --overwrite --quiet > "$LOGS/sim01.log" 2>&1 ||
  fail "simulate ar_table_01" "nerfvins-sim failed" "$LOGS/sim01.log"
"$BIN/nerfvins-sim" --trajectory "$SHARED/data/trajectories/ar_table_02.txt" --out "$OUT/data/loc02" \
  --realism "$REALISM" --start "$LOC_START" --duration "$LOC_SECONDS" --overwrite --quiet > "$LOGS/sim02.log" 2>&1 ||
  fail "simulate ar_table_02" "nerfvins-sim failed" "$LOGS/sim02.log"

# ---- 2. NeRF map -------------------------------------------------------------------------
say "step 2/6: training the NeRF map (renderer_nerf, preset demo; progress below, log $LOGS/map.log)"
mkdir -p "$OUT/maps"
printf 'preset: demo\n' > "$OUT/nerf_demo.yaml"
"$BIN/nerfvins-map" build --dataset "$OUT/data/map01" --renderer nerf --config "$OUT/nerf_demo.yaml" \
  --resolution 212x120 --out "$OUT/maps/demo_nerf" --name demo_nerf --force 2>&1 |
  tee "$LOGS/map.log" | grep --line-buffered -E '^\[nerf\]|keyframes|held-out|PSNR' || true
[[ ${PIPESTATUS[0]} -eq 0 ]] || fail "NeRF map" "nerfvins-map build failed" "$LOGS/map.log"
PSNR=$(grep -E '^ *psnr_heldout:' "$OUT/maps/demo_nerf/map.yaml" | head -1 | awk '{printf "%.2f", $2}')

# ---- 3. server ----------------------------------------------------------------------------
say "step 3/6: starting nerfvins-server on loopback (config/server.yaml, maps $OUT/maps)"
rm -f "$OUT/server.port"
"$BIN/nerfvins-server" --config "$ROOT/config/server.yaml" --listen 127.0.0.1:0 \
  --maps-dir "$OUT/maps" --port-file "$OUT/server.port" > "$LOGS/server.log" 2>&1 &
SERVER_PID=$!
for _ in $(seq 1 100); do
  [[ -s "$OUT/server.port" ]] && break
  kill -0 "$SERVER_PID" 2>/dev/null || fail "server" "nerfvins-server exited" "$LOGS/server.log"
  sleep 0.1
done
[[ -s "$OUT/server.port" ]] || fail "server" "no port after 10 s" "$LOGS/server.log"
ADDR="127.0.0.1:$(cat "$OUT/server.port")"

# ---- 4. stream ----------------------------------------------------------------------------
say "step 4/6: streaming ar_table_02 to $ADDR: VIO only"
"$BIN/nerfvins-client" stream --server "$ADDR" --dataset "$OUT/data/loc02" --init gt --lossless \
  --preset "$VIO_PRESET" --out "$OUT/vio.txt" --quiet > "$LOGS/stream_vio.log" 2>&1 ||
  fail "stream (VIO)" "nerfvins-client stream failed" "$LOGS/stream_vio.log"
say "step 4/6: streaming ar_table_02 to $ADDR: NeRF-VINS (map session demo_nerf)"
"$BIN/nerfvins-client" stream --server "$ADDR" --dataset "$OUT/data/loc02" --init gt --lossless \
  --map demo_nerf --preset "$MAP_PRESET" --out "$OUT/nerfvins.txt" --quiet > "$LOGS/stream_map.log" 2>&1 ||
  fail "stream (NeRF-VINS)" "nerfvins-client stream failed" "$LOGS/stream_map.log"
MAP_LINE=$(grep -E "^map 'demo_nerf'" "$LOGS/stream_map.log" || echo "map: (no summary line)")

# ---- 5. evaluate ----------------------------------------------------------------------------
say "step 5/6: evaluating against the ground truth (no alignment: the map frame is the world)"
GT="$OUT/data/loc02/mav0/state_groundtruth_estimate0/data.csv"
for name in vio nerfvins; do
  "$BIN/nerfvins-eval" --est "$OUT/$name.txt" --gt "$GT" --align none --segments 1,4 \
    --plot "$OUT/plot_$name.png" --json "$OUT/eval_$name.json" --name "$name" > "$OUT/eval_$name.txt" 2>&1 ||
    fail "evaluate $name" "nerfvins-eval failed" "$OUT/eval_$name.txt"
done
ate() { grep -E "^ATE $2" "$OUT/eval_$1.txt" | awk '{print $4}'; }

# ---- 6. shut down ----------------------------------------------------------------------------
say "step 6/6: stopping the server (SIGTERM)"
kill -TERM "$SERVER_PID"
if wait "$SERVER_PID"; then rc=0; else rc=$?; fi
SERVER_PID=""
[[ $rc -eq 0 ]] || fail "shutdown" "nerfvins-server exited with $rc" "$LOGS/server.log"

RUN_S=$(( $(date +%s) - T_BUILT ))
{
  echo "# NeRF-VINS demo ($(date -u +%Y-%m-%dT%H:%M:%SZ))"
  echo
  echo "World: $REALISM (nerfvins-sim --realism $REALISM; estimator presets $VIO_PRESET, $MAP_PRESET)."
  echo "Both sessions start from the ground-truth state (--init gt: an evaluation setting, not what a"
  echo "user has; map-based initialization is not built yet), so the map frame is the simulator's world."
  echo "Localization: simulated ar_table_02, ${LOC_SECONDS} s from ${LOC_START} s; map: NeRF (demo preset,"
  echo "held-out PSNR ${PSNR:-?} dB) of ar_table_01's first ${MAP_SECONDS} s. ATE without alignment (RMSE)."
  echo
  echo "| method | ATE pos [cm] | ATE rot [deg] |"
  echo "|---|---|---|"
  echo "| VIO only | $(ate vio 'pos') | $(ate vio 'rot') |"
  echo "| NeRF-VINS | $(ate nerfvins 'pos') | $(ate nerfvins 'rot') |"
  echo
  echo "$MAP_LINE"
  echo
  echo "Run time after the build: ${RUN_S} s; in all, packages and build included: $(elapsed) s."
  echo "Plots: plot_vio.png, plot_nerfvins.png."
} > "$OUT/summary.md"
echo
cat "$OUT/summary.md"
echo
say "done: everything is in $OUT"
