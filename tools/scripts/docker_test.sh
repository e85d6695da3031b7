#!/usr/bin/env bash
# The real Docker deployment test (issue 17): builds the images, starts the
# compose deployment with its secure defaults (TLS + bearer token, secrets
# made on first start by docker/secrets-init.sh) and streams a simulated
# segment to it.
#
#   tools/scripts/docker_test.sh [--skip-code N] [--keep] [--no-build] [--out DIR]
#
# Steps (each prints its wall time; the summary goes to DIR/summary.txt):
#   1. base images debian:bookworm and debian:bookworm-slim: when missing
#      (no registry is reachable here), made with debootstrap --variant=minbase
#      and `docker import` (apt works in the builds with --network host);
#   2. docker build (legacy builder, --network host) of the runtime and lb
#      targets from the tracked and untracked-but-not-ignored files; the
#      image size and build time are recorded;
#   3. a 4 s segment of the AR-table simulation (nerfvins-sim in the image,
#      the shared calibration and trajectory of ../shared);
#   4. `docker-compose up` of the default profile with the host-network
#      override (dockerd without a bridge): the secrets are made, the server
#      starts healthy over TLS; a client container streams the segment with
#      the generated CA and token (lossless) and must get as many poses as the
#      same stream to a plaintext server run on the host from the same image's
#      binaries; a client without the token is refused (UNAUTHENTICATED);
#      `docker-compose stop` ends the server with exit code 0 (graceful);
#   5. the same for `--profile lb` with two replicas behind nginx (TLS both
#      ways): 4 concurrent sessions through the balancer, each replica serves
#      at least one; then `down -v`.
# --skip-code  exit code when no Docker daemon (or docker-compose, or the
#              shared data) is available (default 0; ctest passes 77 = skip);
#              the skip is printed loudly either way
# --keep       leave the deployment up and the work folder in place
# --no-build   use existing nerfvins/server:test and nerfvins/lb:test images
# --out DIR    work folder (default a fresh temp folder)
# Environment: NERFVINS_SHARED (default <repo>/../shared),
# DEBIAN_MIRROR (default http://deb.debian.org/debian), NERFVINS_JOBS (build jobs).
# Exit: 0 passed; 1 failed; the skip code when it could not run.
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
SKIP_CODE=0
KEEP=0
BUILD=1
OUT=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --skip-code) SKIP_CODE="${2:-}"; shift ;;
    --keep) KEEP=1 ;;
    --no-build) BUILD=0 ;;
    --out) OUT="${2:-}"; shift ;;
    -h|--help) sed -n '2,34p' "$0"; exit 0 ;;
    *) echo "docker_test.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
SHARED="${NERFVINS_SHARED:-$ROOT/../shared}"
MIRROR="${DEBIAN_MIRROR:-http://deb.debian.org/debian}"
IMG=nerfvins/server:test
LB_IMG=nerfvins/lb:test
PROJECT=nvdockertest
now() { date +%s; }
log() { echo "[docker_test] $*"; }
skip() {
  echo "" >&2
  echo "**********************************************************************" >&2
  echo "SKIPPED: docker_test.sh: $*" >&2
  echo "**********************************************************************" >&2
  exit "$SKIP_CODE"
}
FAILED=0
fail() { log "FAIL: $*"; FAILED=1; }
declare -a SUMMARY=()

command -v docker >/dev/null || skip "no docker CLI (apt-get install docker.io)"
docker info >/dev/null 2>&1 ||
  skip "no Docker daemon (start one, e.g. dockerd --storage-driver vfs --bridge none --iptables=false &)"
command -v docker-compose >/dev/null || skip "no docker-compose (apt-get install docker-compose)"
[[ -f "$SHARED/data/trajectories/ar_table_01.txt" ]] ||
  skip "the shared data is not at $SHARED (set NERFVINS_SHARED)"
SHARED="$(cd "$SHARED" && pwd)"
[[ -n "$OUT" ]] || OUT="$(mktemp -d /tmp/nerfvins-docker-test.XXXXXX)"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
log "work folder $OUT"
T_ALL=$(now)

# docker-compose 1.29 cannot drop `ports:` in an override, and host networking
# refuses port bindings: the test runs a copy of docker-compose.yml without
# them, and without `ulimits:` where the hard limit of this machine is lower
# than the file asks for (a sandboxed dockerd cannot raise it); everything
# else as committed, plus the host-network override.
python3 - "$ROOT/docker/docker-compose.yml" "$OUT/docker-compose.noports.yml" <<'PY'
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
import resource
hard = resource.getrlimit(resource.RLIMIT_NOFILE)[1]
for svc in c["services"].values():
    svc.pop("ports", None)
    nofile = svc.get("ulimits", {}).get("nofile", {})
    if isinstance(nofile, dict) and nofile.get("hard", 0) > hard:
        print("[docker_test] note: ulimits.nofile %s above this machine's hard limit %d: left out" % (nofile, hard))
        svc.pop("ulimits")
yaml.safe_dump(c, open(sys.argv[2], "w"), sort_keys=False)
PY
compose() {
  docker-compose -p "$PROJECT" --project-directory "$ROOT/docker" -f "$OUT/docker-compose.noports.yml" \
    -f "$ROOT/docker/docker-compose.hostnet.yml" "$@"
}
cleanup() {
  if [[ $KEEP -eq 0 ]]; then
    compose --profile lb down -v --timeout 20 >/dev/null 2>&1 || true
    [[ -n "${HOST_PID:-}" ]] && kill "$HOST_PID" 2>/dev/null
  fi
}
trap cleanup EXIT
export NERFVINS_IMAGE=nerfvins/server NERFVINS_LB_IMAGE=nerfvins/lb NERFVINS_TAG=test
export NERFVINS_MAPS_DIR="$OUT/maps" NERFVINS_PORT=50051 NERFVINS_LB_PORT=50052
mkdir -p "$OUT/maps"

# ---- 1. base images ------------------------------------------------------------
t0=$(now)
if ! docker image inspect debian:bookworm >/dev/null 2>&1 ||
   ! docker image inspect debian:bookworm-slim >/dev/null 2>&1; then
  command -v debootstrap >/dev/null || { log "FAIL: debootstrap is needed (apt-get install debootstrap)"; exit 1; }
  log "== making debian:bookworm(-slim) with debootstrap --variant=minbase ($MIRROR)"
  rm -rf "$OUT/rootfs"
  if ! debootstrap --variant=minbase bookworm "$OUT/rootfs" "$MIRROR" >"$OUT/debootstrap.log" 2>&1; then
    tail -20 "$OUT/debootstrap.log"
    log "FAIL: debootstrap"
    exit 1
  fi
  tar -C "$OUT/rootfs" -c . | docker import - debian:bookworm >/dev/null || { log "FAIL: docker import"; exit 1; }
  docker tag debian:bookworm debian:bookworm-slim
  rm -rf "$OUT/rootfs"
fi
SUMMARY+=("base images: $(( $(now) - t0 )) s")

# ---- 2. images -----------------------------------------------------------------
if [[ $BUILD -eq 1 ]]; then
  log "== building $IMG and $LB_IMG (legacy builder, --network host)"
  (cd "$ROOT" && git ls-files -co --exclude-standard -z | tar --null -T - -cf "$OUT/context.tar")
  log "build context: $(du -h "$OUT/context.tar" | cut -f1)"
  t0=$(now)
  if ! DOCKER_BUILDKIT=0 docker build --network host -f docker/Dockerfile --target runtime \
      --build-arg NERFVINS_JOBS="${NERFVINS_JOBS:-}" -t "$IMG" - <"$OUT/context.tar" >"$OUT/build.log" 2>&1; then
    tail -40 "$OUT/build.log"
    log "FAIL: docker build (log: $OUT/build.log)"
    exit 1
  fi
  BUILD_S=$(( $(now) - t0 ))
  t0=$(now)
  # (The same build args as above, so the build stage comes from the cache.)
  if ! DOCKER_BUILDKIT=0 docker build --network host -f docker/Dockerfile --target lb \
      --build-arg NERFVINS_JOBS="${NERFVINS_JOBS:-}" -t "$LB_IMG" - <"$OUT/context.tar" \
      >"$OUT/build-lb.log" 2>&1; then
    tail -40 "$OUT/build-lb.log"
    log "FAIL: docker build --target lb"
    exit 1
  fi
  SUMMARY+=("image build: runtime $BUILD_S s, lb $(( $(now) - t0 )) s (after runtime)")
fi
SIZE=$(docker image inspect -f '{{.Size}}' "$IMG")
LB_SIZE=$(docker image inspect -f '{{.Size}}' "$LB_IMG")
SUMMARY+=("image size: $IMG $((SIZE / 1000000)) MB, $LB_IMG $((LB_SIZE / 1000000)) MB")
log "${SUMMARY[-1]}"

# ---- 3. a simulated segment ----------------------------------------------------
t0=$(now)
mkdir -p "$OUT/data" && chmod 0777 "$OUT/data"
if ! docker run --rm --network host -v "$SHARED:/shared:ro" -v "$OUT/data:/data/results" \
    --entrypoint nerfvins-sim "$IMG" --trajectory /shared/data/trajectories/ar_table_01.txt \
    --cam-calib /shared/data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml \
    --imu-calib /shared/data/calib/ar_table_d455/kalibr_imu_chain.yaml \
    --start 2 --duration 4 --gray --quiet --out /data/results/segment >"$OUT/sim.log" 2>&1; then
  cat "$OUT/sim.log"
  log "FAIL: nerfvins-sim in the image"
  exit 1
fi
FRAMES=$(( $(wc -l <"$OUT/data/segment/mav0/cam0/data.csv") - 1 ))
SUMMARY+=("segment: $FRAMES frames ($(( $(now) - t0 )) s)")
log "${SUMMARY[-1]}"

# A client container on the host network; the secrets volume read-only.
client() {  # client NAME ARGS... (nerfvins-client stream ...)
  local name="$1"; shift
  docker run --rm --network host -v "$OUT/data:/data/results" \
    -v "${PROJECT}_nerfvins-secrets:/var/lib/nerfvins/secrets:ro" \
    --entrypoint nerfvins-client "$IMG" stream --dataset /data/results/segment --lossless --quiet "$@" \
    >"$OUT/$name.log" 2>&1
}
poses_of() {
  if [[ -f "$OUT/data/$1" ]]; then grep -cv '^#' "$OUT/data/$1" || true; else echo 0; fi
}
TLS_ARGS=(--tls-roots /var/lib/nerfvins/secrets/ca.crt --tls-server-name localhost
          --token-file /var/lib/nerfvins/secrets/token)

# ---- the same stream to a server on the host (plaintext loopback) ------------------
t0=$(now)
mkdir -p "$OUT/host"
cat >"$OUT/host/server.yaml" <<EOF
listen: "127.0.0.1:50071"
plugins: {default_descriptor: ""}
EOF
docker run --rm -d --name "${PROJECT}_hostserver" --network host -v "$OUT/host:/etc/host:ro" \
  "$IMG" --config /etc/host/server.yaml >/dev/null
HOST_PID=""
for _ in $(seq 1 50); do
  docker run --rm --network host --entrypoint nerfvins-health-probe "$IMG" --address 127.0.0.1:50071 \
    --timeout 2 --quiet && break
  sleep 0.5
done
docker run --rm --network host -v "$OUT/data:/data/results" --entrypoint nerfvins-client "$IMG" \
  stream --dataset /data/results/segment --lossless --quiet --server 127.0.0.1:50071 \
  --out /data/results/host.tum >"$OUT/host-client.log" 2>&1 || fail "the host-side stream failed: $(tail -3 "$OUT/host-client.log")"
docker stop -t 15 "${PROJECT}_hostserver" >/dev/null 2>&1
HOST_POSES=$(poses_of host.tum)
SUMMARY+=("host (not in compose) server: $HOST_POSES poses for $FRAMES frames ($(( $(now) - t0 )) s)")
log "${SUMMARY[-1]}"

# ---- 4. compose, default profile ---------------------------------------------------
t0=$(now)
log "== docker-compose up (default profile, secure defaults)"
compose config >"$OUT/compose-config.yml" 2>&1 || fail "docker-compose config"
if ! compose up -d --no-build >"$OUT/up.log" 2>&1; then
  cat "$OUT/up.log"
  fail "docker-compose up"
fi
healthy=0
for _ in $(seq 1 60); do
  st="$(docker inspect -f '{{.State.Health.Status}}' "${PROJECT}_nerfvins-server_1" 2>/dev/null || true)"
  [[ "$st" == healthy ]] && { healthy=1; break; }
  sleep 1
done
[[ $healthy -eq 1 ]] || { compose logs >"$OUT/compose-logs.txt" 2>&1; fail "nerfvins-server never became healthy (logs: $OUT/compose-logs.txt)"; }
compose logs nerfvins-secrets 2>&1 | grep -q "made a CA" || fail "the secrets were not made on first start"
compose logs nerfvins-server 2>&1 | grep -q "(TLS)" || fail "the server does not listen with TLS"
SUMMARY+=("compose up to healthy (TLS + token): $(( $(now) - t0 )) s")
log "${SUMMARY[-1]}"

client with-token --server 127.0.0.1:50051 "${TLS_ARGS[@]}" --out /data/results/compose.tum ||
  fail "the client with the token failed: $(tail -3 "$OUT/with-token.log")"
COMPOSE_POSES=$(poses_of compose.tum)
[[ "$COMPOSE_POSES" -eq "$HOST_POSES" && "$COMPOSE_POSES" -gt 0 ]] ||
  fail "compose server gave $COMPOSE_POSES poses, the host server $HOST_POSES"
SUMMARY+=("compose server (TLS + token): $COMPOSE_POSES poses (host: $HOST_POSES)")
log "${SUMMARY[-1]}"
if client no-token --server 127.0.0.1:50051 --tls-roots /var/lib/nerfvins/secrets/ca.crt \
    --tls-server-name localhost --out /data/results/none.tum; then
  fail "a client without the token was served"
fi
grep -q "UNAUTHENTICATED" "$OUT/no-token.log" || fail "no UNAUTHENTICATED for the client without a token: $(tail -3 "$OUT/no-token.log")"
if client plaintext --server 127.0.0.1:50051 --token-file /var/lib/nerfvins/secrets/token \
    --out /data/results/plain.tum; then
  fail "a plaintext client was served by the TLS server"
fi
SUMMARY+=("without the token: refused ($(grep -o 'UNAUTHENTICATED[^\n]*' "$OUT/no-token.log" | head -1 | cut -c1-80)); plaintext: refused")
log "${SUMMARY[-1]}"
t0=$(now)
compose stop --timeout 20 nerfvins-server >"$OUT/stop.log" 2>&1 || fail "docker-compose stop"
code="$(docker inspect -f '{{.State.ExitCode}}' "${PROJECT}_nerfvins-server_1" 2>/dev/null)"
[[ "$code" == 0 ]] || fail "nerfvins-server exited with $code on stop"
SUMMARY+=("stop: exit code $code after $(( $(now) - t0 )) s")
log "${SUMMARY[-1]}"

# ---- 5. compose, profile lb (two replicas behind nginx) ------------------------------
t0=$(now)
log "== docker-compose --profile lb up (2 replicas + nginx, TLS both ways)"
if ! compose --profile lb up -d --no-build >"$OUT/up-lb.log" 2>&1; then
  cat "$OUT/up-lb.log"
  fail "docker-compose --profile lb up"
fi
healthy=0
for _ in $(seq 1 90); do
  st="$(docker inspect -f '{{.State.Health.Status}}' "${PROJECT}_lb_1" 2>/dev/null || true)"
  [[ "$st" == healthy ]] && { healthy=1; break; }
  sleep 1
done
[[ $healthy -eq 1 ]] || { compose --profile lb logs >"$OUT/compose-lb-logs.txt" 2>&1; fail "lb never became healthy (logs: $OUT/compose-lb-logs.txt)"; }
SUMMARY+=("lb profile up to healthy: $(( $(now) - t0 )) s")
pids=()
for i in 1 2 3 4; do
  client "lb-$i" --server 127.0.0.1:50052 "${TLS_ARGS[@]}" --out "/data/results/lb-$i.tum" &
  pids+=($!)
done
lb_ok=1
for p in "${pids[@]}"; do wait "$p" || lb_ok=0; done
[[ $lb_ok -eq 1 ]] || fail "a session through the balancer failed: $(tail -3 "$OUT/lb-1.log")"
per=""
for i in 1 2 3 4; do
  n=$(poses_of "lb-$i.tum")
  per+="$n "
  [[ "$n" -eq "$HOST_POSES" ]] || fail "session $i through the balancer: $n poses, want $HOST_POSES"
done
s1=$(compose --profile lb logs server-1 2>&1 | grep -c "opened: client")
s2=$(compose --profile lb logs server-2 2>&1 | grep -c "opened: client")
[[ "$s1" -ge 1 && "$s2" -ge 1 ]] || fail "the balancer did not spread the sessions: server-1 $s1, server-2 $s2"
SUMMARY+=("lb: 4 sessions, poses $per; server-1 served $s1, server-2 served $s2")
log "${SUMMARY[-1]}"
t0=$(now)
compose --profile lb stop --timeout 20 >"$OUT/stop-lb.log" 2>&1 || fail "docker-compose --profile lb stop"
for c in server-1 server-2; do
  code="$(docker inspect -f '{{.State.ExitCode}}' "${PROJECT}_${c}_1" 2>/dev/null)"
  [[ "$code" == 0 ]] || fail "$c exited with $code on stop"
done
if [[ $KEEP -eq 0 ]]; then
  compose --profile lb down -v --timeout 20 >"$OUT/down.log" 2>&1 || fail "docker-compose down"
  left="$(docker ps -aq --filter "label=com.docker.compose.project=$PROJECT")"
  [[ -z "$left" ]] || fail "containers left after down: $left"
fi
SUMMARY+=("lb stop + down: $(( $(now) - t0 )) s")
SUMMARY+=("all: $(( $(now) - T_ALL )) s")

echo
log "summary:"
printf '  %s\n' "${SUMMARY[@]}" | tee "$OUT/summary.txt"
if [[ $FAILED -ne 0 ]]; then
  log "FAILED (logs in $OUT)"
  exit 1
fi
log "passed"
[[ $KEEP -eq 1 ]] || rm -rf "$OUT/data" "$OUT/context.tar"
exit 0
