#!/usr/bin/env bash
# Renders nginx.conf.template (next to this script) to stdout.
#
#   render-nginx-conf.sh --listen ADDR --backend HOST:PORT [--backend HOST:PORT ...]
#                        --runtime-dir DIR [--workers N|auto] [--error-log PATH|stderr]
#                        [--access-log PATH|off] [--template FILE]
#                        [--tls-cert PEM --tls-key PEM] [--upstream-ca PEM [--upstream-name NAME]]
#
# --listen       nginx's listen address (host:port or port), HTTP/2 cleartext
# --backend      a nerfvins-server replica (repeat; at least one)
# --runtime-dir  pid file, temp folders and (by default) the logs; must exist
#                and be writable by the user nginx runs as
# --workers      worker_processes (default auto)
# --error-log    default <runtime-dir>/error.log ("stderr" for containers)
# --access-log   default <runtime-dir>/access.log ("off" to disable)
# --tls-cert/--tls-key  nginx listens with TLS (HTTP/2 over TLS) with this
#                certificate and key (default: cleartext h2c)
# --upstream-ca  the replicas speak TLS: grpcs:// upstreams, verified against
#                this CA, expecting --upstream-name (default localhost) in
#                their certificates (default: grpc:// cleartext)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
template="$here/nginx.conf.template"
listen="" runtime_dir="" workers="auto" error_log="" access_log=""
tls_cert="" tls_key="" upstream_ca="" upstream_name="localhost"
backends=()
die() { echo "render-nginx-conf.sh: $*" >&2; exit 2; }
while [[ $# -gt 0 ]]; do
  case "$1" in
    --listen) listen="${2:-}"; shift ;;
    --backend) backends+=("${2:-}"); shift ;;
    --runtime-dir) runtime_dir="${2:-}"; shift ;;
    --workers) workers="${2:-}"; shift ;;
    --error-log) error_log="${2:-}"; shift ;;
    --access-log) access_log="${2:-}"; shift ;;
    --template) template="${2:-}"; shift ;;
    --tls-cert) tls_cert="${2:-}"; shift ;;
    --tls-key) tls_key="${2:-}"; shift ;;
    --upstream-ca) upstream_ca="${2:-}"; shift ;;
    --upstream-name) upstream_name="${2:-}"; shift ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  shift
done
[[ -n "$listen" ]] || die "--listen is required"
[[ -n "$runtime_dir" ]] || die "--runtime-dir is required"
[[ -d "$runtime_dir" ]] || die "--runtime-dir '$runtime_dir' is not a directory"
[[ ${#backends[@]} -gt 0 ]] || die "at least one --backend HOST:PORT is required"
[[ -f "$template" ]] || die "template '$template' not found"
[[ "$workers" == auto || "$workers" =~ ^[1-9][0-9]*$ ]] || die "--workers must be auto or a positive number, got '$workers'"
# Values go into an nginx config: no whitespace, quotes, semicolons or braces.
if [[ -n "$tls_cert" && -z "$tls_key" ]] || [[ -z "$tls_cert" && -n "$tls_key" ]]; then
  die "--tls-cert and --tls-key go together"
fi
for v in "$listen" "$runtime_dir" "${backends[@]}" "$error_log" "$access_log" "$tls_cert" "$tls_key" "$upstream_ca" "$upstream_name"; do
  [[ "$v" =~ [[:space:]\;\{\}\"\'] ]] && die "value '$v' contains a character nginx would misread"
done
for b in "${backends[@]}"; do
  [[ "$b" =~ ^[A-Za-z0-9._-]+:[0-9]+$ || "$b" =~ ^\[[0-9A-Fa-f:]+\]:[0-9]+$ ]] ||
    die "--backend must be HOST:PORT, got '$b'"
done
runtime_dir="${runtime_dir%/}"
[[ -n "$error_log" ]] || error_log="$runtime_dir/error.log"
[[ -n "$access_log" ]] || access_log="$runtime_dir/access.log"
# (nginx creates the temp folders itself, owned by its worker user.)

server_lines=""
for b in "${backends[@]}"; do
  server_lines+="    server $b max_fails=1 fail_timeout=10s;"$'\n'
done
server_lines="${server_lines%$'\n'}"

listen_tls="" server_tls="" upstream_scheme="grpc" upstream_tls=""
if [[ -n "$tls_cert" ]]; then
  listen_tls=" ssl"
  server_tls="    ssl_certificate $tls_cert;"$'\n'"    ssl_certificate_key $tls_key;"$'\n'"    ssl_protocols TLSv1.2 TLSv1.3;"
fi
if [[ -n "$upstream_ca" ]]; then
  upstream_scheme="grpcs"
  upstream_tls="      grpc_ssl_verify on;"$'\n'"      grpc_ssl_trusted_certificate $upstream_ca;"$'\n'"      grpc_ssl_name $upstream_name;"$'\n'"      grpc_ssl_server_name on;"
fi

out="$(<"$template")"
out="${out//@LISTEN@/$listen}"
out="${out//@RUNTIME_DIR@/$runtime_dir}"
out="${out//@WORKERS@/$workers}"
out="${out//@ERROR_LOG@/$error_log}"
out="${out//@ACCESS_LOG@/$access_log}"
out="${out//@BACKENDS@/$server_lines}"
out="${out//@LISTEN_TLS@/$listen_tls}"
out="${out//@SERVER_TLS@/$server_tls}"
out="${out//@UPSTREAM_SCHEME@/$upstream_scheme}"
out="${out//@UPSTREAM_TLS@/$upstream_tls}"
if grep -qE '@[A-Z_]+@' <<<"$out"; then
  die "unreplaced token in $template: $(grep -oE '@[A-Z_]+@' <<<"$out" | sort -u | tr '\n' ' ')"
fi
printf '%s\n' "$out"
