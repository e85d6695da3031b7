#!/usr/bin/env bash
# Makes the deployment's secrets on first start (docker-compose.yml service
# nerfvins-secrets; also usable by hand): a self-signed CA, a server
# certificate signed by it, and a bearer token. Never committed: they are
# written to a volume (default /var/lib/nerfvins/secrets), and a second run
# keeps what is there.
#
#   secrets-init.sh [--dir DIR] [--names NAME,NAME,...] [--owner UID:GID] [--force]
#
# --dir    where to write (default $NERFVINS_SECRETS_DIR or /var/lib/nerfvins/secrets)
# --names  DNS names of the server certificate (default $NERFVINS_TLS_NAMES or
#          "localhost,nerfvins-server,server-1,server-2,lb"); IP 127.0.0.1 is
#          always included
# --owner  chown the files (default: leave them; the image's server runs as 10001)
# --force  make new secrets even if some exist
# Files: ca.crt (give it to clients: --tls-roots), ca.key, server.crt,
# server.key, token (one line: give it to clients: --token-file), tokens.txt
# (the server's auth.token_file). Keys and tokens are mode 0640, the rest 0644.
# Exit: 0 made or already there; 1 openssl failed; 2 bad arguments.
set -euo pipefail
dir="${NERFVINS_SECRETS_DIR:-/var/lib/nerfvins/secrets}"
names="${NERFVINS_TLS_NAMES:-localhost,nerfvins-server,server-1,server-2,lb}"
owner=""
force=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --dir) dir="${2:-}"; shift ;;
    --names) names="${2:-}"; shift ;;
    --owner) owner="${2:-}"; shift ;;
    --force) force=1 ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "secrets-init.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
  shift
done
[[ -n "$dir" ]] || { echo "secrets-init.sh: --dir is empty" >&2; exit 2; }
[[ "$names" =~ ^[A-Za-z0-9.,-]+$ ]] || { echo "secrets-init.sh: --names must be DNS names separated by commas" >&2; exit 2; }
command -v openssl >/dev/null || { echo "secrets-init.sh: openssl is required" >&2; exit 1; }
mkdir -p "$dir"
if [[ $force -eq 0 && -s "$dir/server.crt" && -s "$dir/server.key" && -s "$dir/ca.crt" && -s "$dir/tokens.txt" ]]; then
  echo "secrets-init.sh: secrets already in $dir (kept; --force makes new ones)"
  exit 0
fi
umask 027
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
san="IP:127.0.0.1"
IFS=',' read -r -a list <<<"$names"
for n in "${list[@]}"; do san+=",DNS:$n"; done
openssl req -x509 -newkey rsa:3072 -nodes -days 3650 -subj "/CN=nerfvins deployment CA" \
  -keyout "$tmp/ca.key" -out "$tmp/ca.crt" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  >"$tmp/log" 2>&1 || { cat "$tmp/log" >&2; exit 1; }
openssl req -newkey rsa:3072 -nodes -subj "/CN=${list[0]}" -keyout "$tmp/server.key" \
  -out "$tmp/server.csr" >"$tmp/log" 2>&1 || { cat "$tmp/log" >&2; exit 1; }
printf 'subjectAltName=%s\nbasicConstraints=CA:FALSE\nkeyUsage=digitalSignature,keyEncipherment\nextendedKeyUsage=serverAuth\n' \
  "$san" >"$tmp/ext.cnf"
openssl x509 -req -in "$tmp/server.csr" -CA "$tmp/ca.crt" -CAkey "$tmp/ca.key" -CAcreateserial \
  -days 825 -extfile "$tmp/ext.cnf" -out "$tmp/server.crt" >"$tmp/log" 2>&1 ||
  { cat "$tmp/log" >&2; exit 1; }
openssl rand -hex 32 >"$tmp/token"
{ echo "# bearer tokens of this deployment (made by secrets-init.sh), one per line"; cat "$tmp/token"; } >"$tmp/tokens.txt"
for f in ca.key server.key token tokens.txt; do chmod 0640 "$tmp/$f"; done
for f in ca.crt server.crt; do chmod 0644 "$tmp/$f"; done
for f in ca.crt ca.key server.crt server.key token tokens.txt; do mv -f "$tmp/$f" "$dir/$f"; done
[[ -z "$owner" ]] || chown "$owner" "$dir" "$dir"/{ca.crt,ca.key,server.crt,server.key,token,tokens.txt}
echo "secrets-init.sh: made a CA, a server certificate for $san and a token in $dir"
