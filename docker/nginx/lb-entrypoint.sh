#!/usr/bin/env bash
# Entry point of the lb image (docker/Dockerfile, target lb): renders the
# nginx config from the environment and runs nginx in the foreground.
#   NERFVINS_LB_BACKENDS     replicas, "host:port host:port ..." (or comma-separated)
#   NERFVINS_LB_LISTEN       listen address (default 0.0.0.0:50051)
#   NERFVINS_LB_WORKERS      worker_processes (default auto)
#   NERFVINS_LB_RUNTIME_DIR  pid and temp files (default /tmp/nginx)
#   NERFVINS_LB_TLS_CERT / NERFVINS_LB_TLS_KEY  nginx listens with TLS (PEM files)
#   NERFVINS_LB_UPSTREAM_CA  the replicas speak TLS, verified against this CA
#   NERFVINS_LB_UPSTREAM_NAME  the name expected in their certificates (default localhost)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
dir="${NERFVINS_LB_RUNTIME_DIR:-/tmp/nginx}"
mkdir -p "$dir"
args=()
for b in ${NERFVINS_LB_BACKENDS//,/ }; do args+=(--backend "$b"); done
tls=()
[[ -z "${NERFVINS_LB_TLS_CERT:-}" ]] || tls+=(--tls-cert "$NERFVINS_LB_TLS_CERT" --tls-key "${NERFVINS_LB_TLS_KEY:-}")
[[ -z "${NERFVINS_LB_UPSTREAM_CA:-}" ]] ||
  tls+=(--upstream-ca "$NERFVINS_LB_UPSTREAM_CA" --upstream-name "${NERFVINS_LB_UPSTREAM_NAME:-localhost}")
if [[ ${#args[@]} -eq 0 ]]; then
  echo "lb-entrypoint.sh: NERFVINS_LB_BACKENDS is empty (want \"server-1:50051 server-2:50051\")" >&2
  exit 2
fi
"$here/render-nginx-conf.sh" --listen "${NERFVINS_LB_LISTEN:-0.0.0.0:50051}" --runtime-dir "$dir" \
  --workers "${NERFVINS_LB_WORKERS:-auto}" --error-log stderr --access-log /dev/stdout "${args[@]}" "${tls[@]}" \
  >"$dir/nginx.conf"
echo "lb-entrypoint.sh: nginx on ${NERFVINS_LB_LISTEN:-0.0.0.0:50051} -> ${NERFVINS_LB_BACKENDS}" >&2
exec nginx -p "$dir" -c "$dir/nginx.conf"
