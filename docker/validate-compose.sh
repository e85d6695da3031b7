#!/usr/bin/env bash
# Validates the compose files without a Docker engine (docker-compose config
# only parses, interpolates and checks the schema):
#   1. docker-compose.yml, default profile: nerfvins-server only by default;
#   2. --profile lb: the replicas and nginx (lb) are defined with profile lb,
#      lb depends on every replica being healthy and names each in
#      NERFVINS_LB_BACKENDS;
#   3. with docker-compose.jetson.yml: runtime nvidia, platform linux/arm64;
#   4. the commented GPU reservation, uncommented, is valid too;
#   5. secure by default (issue 17): docker/config/server.yaml has TLS and a
#      token file and no `insecure: true`; every server mounts the secrets
#      volume read-only, waits for nerfvins-secrets (secrets-init.sh) and
#      health-checks over TLS; lb speaks TLS to clients and replicas;
#   6. the host-network override (docker-compose.hostnet.yml) is valid.
# Every service must have a healthcheck. Exit 0 = valid, 1 = invalid,
# 77 = docker-compose is not installed (ctest SKIP_RETURN_CODE).
#   docker/validate-compose.sh [--compose /path/to/docker-compose]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
compose="$(command -v docker-compose || true)"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --compose) compose="$2"; shift ;;
    -h|--help) sed -n '2,18p' "$0"; exit 0 ;;
    *) echo "validate-compose.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done
if [[ -z "$compose" ]]; then
  echo "SKIPPED: docker-compose is not installed (Debian package docker-compose)" >&2
  exit 77
fi
python3 -c 'import yaml' 2>/dev/null || { echo "validate-compose.sh: python3-yaml is needed" >&2; exit 1; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "[compose] $("$compose" version --short 2>/dev/null || "$compose" --version)"

# Interpolated paths are checked by `config`; point the maps volume somewhere that exists.
export NERFVINS_MAPS_DIR="${NERFVINS_MAPS_DIR:-$tmp}"

check() {  # check NAME PYTHON-ASSERTIONS (the config as `c`) -- compose args...
  local name="$1" py="$2"
  shift 2
  if ! "$compose" "$@" config >"$tmp/out.yml" 2>"$tmp/err.txt"; then
    echo "[compose] FAIL $name: docker-compose $* config:" >&2
    cat "$tmp/err.txt" >&2
    return 1
  fi
  if ! python3 - "$tmp/out.yml" "$name" <<PY
import sys, yaml
c = yaml.safe_load(open(sys.argv[1]))
s = c["services"]
def fail(msg):
    print("[compose] FAIL %s: %s" % (sys.argv[2], msg), file=sys.stderr)
    sys.exit(1)
for n, svc in s.items():
    if "healthcheck" not in svc:
        fail("service %s has no healthcheck" % n)
$py
PY
  then
    return 1
  fi
  echo "[compose] ok   $name"
}

f=(-f "$here/docker-compose.yml")
status=0
check "default profile" '
srv = s["nerfvins-server"]
if srv.get("profiles"): fail("nerfvins-server must be in the default profile")
if not any(str(p.get("target") if isinstance(p, dict) else p).endswith("50051") for p in srv.get("ports", [])):
    fail("nerfvins-server must publish 50051")
vols = [v if isinstance(v, str) else "%s:%s%s" % (v.get("source"), v.get("target"), ":ro" if v.get("read_only") else "") for v in srv["volumes"]]
for target, ro in (("/data/maps", True), ("/etc/nerfvins", True), ("/data/results", False)):
    m = [v for v in vols if (":" + target) in v]
    if not m: fail("no volume at " + target)
    if ro and not m[0].endswith(":ro"): fail(target + " must be read-only")
if srv["build"]["target"] != "runtime": fail("nerfvins-server builds the runtime stage")
' "${f[@]}" || status=1

check "secure defaults" '
cfg = yaml.safe_load(open("'"$here"'/config/server.yaml"))
if not cfg.get("tls", {}).get("cert_file") or not cfg["tls"].get("key_file"): fail("server.yaml: TLS is off")
if not cfg.get("auth", {}).get("token_file") and not cfg.get("auth", {}).get("tokens"): fail("server.yaml: auth is off")
if cfg.get("insecure"): fail("server.yaml: insecure: true")
if cfg.get("auth", {}).get("public_reflection"): fail("server.yaml: reflection without a token")
sec = s["nerfvins-secrets"]
if "secrets-init.sh" not in " ".join(sec.get("entrypoint", [])): fail("nerfvins-secrets must run secrets-init.sh")
srv = s["nerfvins-server"]
vols = [v if isinstance(v, str) else "%s:%s%s" % (v.get("source"), v.get("target"), ":ro" if v.get("read_only") else "") for v in srv["volumes"]]
m = [v for v in vols if ":/var/lib/nerfvins/secrets" in v]
if not m or not m[0].endswith(":ro"): fail("nerfvins-server must mount the secrets volume read-only")
if srv.get("depends_on", {}).get("nerfvins-secrets", {}).get("condition") != "service_completed_successfully":
    fail("nerfvins-server must wait for nerfvins-secrets")
if "--tls" not in srv.get("environment", {}).get("NERFVINS_HEALTH_ARGS", ""): fail("the health check must use TLS")
print("[compose] secure defaults: TLS %s + %s, token file %s" % (cfg["tls"]["cert_file"], cfg["tls"]["key_file"], cfg["auth"]["token_file"]))
' "${f[@]}" || status=1

check "profile lb" '
reps = ["server-1", "server-2"]
for n in reps + ["lb"]:
    if s[n].get("profiles") != ["lb"]: fail(n + " must be in profile lb only")
lb = s["lb"]
if lb["build"]["target"] != "lb": fail("lb builds the lb stage")
backends = lb["environment"]["NERFVINS_LB_BACKENDS"].split()
if sorted(backends) != sorted(r + ":50051" for r in reps): fail("NERFVINS_LB_BACKENDS %s != the replicas" % backends)
deps = lb.get("depends_on", {})
for r in reps:
    if deps.get(r, {}).get("condition") != "service_healthy": fail("lb must wait for %s to be healthy" % r)
env = lb["environment"]
if not env.get("NERFVINS_LB_TLS_CERT") or not env.get("NERFVINS_LB_UPSTREAM_CA"): fail("lb must speak TLS both ways")
' "${f[@]}" --profile lb || status=1

check "host-network override" '
for n in ["nerfvins-server", "server-1", "server-2", "lb", "nerfvins-secrets"]:
    if s[n].get("network_mode") != "host": fail(n + " must use the host network")
if sorted(s["lb"]["environment"]["NERFVINS_LB_BACKENDS"].split()) != ["127.0.0.1:50061", "127.0.0.1:50062"]:
    fail("lb backends must be the replicas on loopback")
' "${f[@]}" -f "$here/docker-compose.hostnet.yml" --profile lb || status=1

check "jetson override" '
srv = s["nerfvins-server"]
if srv.get("runtime") != "nvidia": fail("runtime must be nvidia")
if srv.get("platform") != "linux/arm64": fail("platform must be linux/arm64")
' "${f[@]}" -f "$here/docker-compose.jetson.yml" || status=1

# The GPU reservation as a user would enable it.
grep -q '# \[gpu\] ' "$here/docker-compose.yml" || { echo "[compose] FAIL: no \"# [gpu] \" block" >&2; status=1; }
sed 's/# \[gpu\] //' "$here/docker-compose.yml" >"$tmp/docker-compose.gpu.yml"
check "gpu reservation uncommented" '
d = s["nerfvins-server"]["deploy"]["resources"]["reservations"]["devices"][0]
if d.get("driver") != "nvidia" or "gpu" not in d.get("capabilities", []): fail("bad GPU reservation %s" % d)
' --project-directory "$here" -f "$tmp/docker-compose.gpu.yml" || status=1

exit $status
