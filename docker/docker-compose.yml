# NeRF-VINS localization server deployment (see docker/README.md).
#
#   docker-compose -f docker/docker-compose.yml up -d --build               # one server on :50051
#   docker-compose -f docker/docker-compose.yml --profile lb up -d --build  # + 2 replicas behind nginx on :50052
#   docker-compose -f docker/docker-compose.yml -f docker/docker-compose.jetson.yml up -d   # NVIDIA Jetson
#   docker-compose -f docker/docker-compose.yml -f docker/docker-compose.hostnet.yml up -d  # hosts without a bridge network
#
# Secure by default: every server listens with TLS and requires a bearer
# token. The one-shot service nerfvins-secrets (docker/secrets-init.sh) makes
# a self-signed CA, the server certificate and a token on first start, in the
# named volume nerfvins-secrets (kept across restarts; never in the image or
# the repository). Clients need ca.crt and token from that volume:
#   docker run --rm -v <project>_nerfvins-secrets:/s debian:bookworm-slim cat /s/ca.crt /s/token
#
# Volumes: maps (read-only) from $NERFVINS_MAPS_DIR (default docker/maps),
# the server config (read-only) from $NERFVINS_CONFIG_DIR (default
# docker/config, which holds server.yaml), the secrets (read-only in the
# servers) and a named volume for results at /data/results (writable by the
# container user, uid 10001).
# Checked by docker/validate-compose.sh (docker-compose config, both profiles)
# and run for real by tools/scripts/docker_test.sh.
version: "3.9"

x-nerfvins-server: &nerfvins-server
  image: ${NERFVINS_IMAGE:-nerfvins/server}:${NERFVINS_TAG:-latest}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    target: runtime
  init: true                  # tini as PID 1 forwards SIGTERM to the server
  restart: unless-stopped
  command: ["--config", "/etc/nerfvins/server.yaml"]
  volumes:
    - ${NERFVINS_MAPS_DIR:-./maps}:/data/maps:ro
    - ${NERFVINS_CONFIG_DIR:-./config}:/etc/nerfvins:ro
    - nerfvins-secrets:/var/lib/nerfvins/secrets:ro
    - nerfvins-results:/data/results
  environment:
    # The health probe speaks TLS to the server and checks its certificate.
    NERFVINS_HEALTH_ARGS: "--tls --ca-file /var/lib/nerfvins/secrets/ca.crt --server-name localhost"
  healthcheck:
    test: ["CMD-SHELL", "nerfvins-health-probe --address 127.0.0.1:$${NERFVINS_PORT_IN:-50051} --timeout 3 --quiet $$NERFVINS_HEALTH_ARGS"]
    interval: 10s
    timeout: 5s
    retries: 3
    start_period: 30s
  depends_on:
    nerfvins-secrets: {condition: service_completed_successfully}
  stop_grace_period: 15s      # > shutdown_deadline_s of server.yaml
  ulimits:
    nofile: {soft: 65536, hard: 65536}

services:
  # One-shot: the TLS certificate and the token, made once in the secrets volume.
  nerfvins-secrets:
    image: ${NERFVINS_IMAGE:-nerfvins/server}:${NERFVINS_TAG:-latest}
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: runtime
    user: "0:0"               # writes the volume, then hands the files to uid 10001
    entrypoint: ["/opt/nerfvins/share/nerfvins/secrets-init.sh"]
    command: ["--dir", "/var/lib/nerfvins/secrets", "--owner", "10001:10001"]
    environment:
      NERFVINS_TLS_NAMES: "localhost,nerfvins-server,server-1,server-2,lb"
    volumes:
      - nerfvins-secrets:/var/lib/nerfvins/secrets
    restart: "no"
    healthcheck:
      test: ["CMD-SHELL", "test -s /var/lib/nerfvins/secrets/tokens.txt"]
      interval: 5s
      timeout: 3s
      retries: 3

  nerfvins-server:
    <<: *nerfvins-server
    ports:
      - "${NERFVINS_PORT:-50051}:50051"
    # NVIDIA GPU hosts (Docker with the NVIDIA Container Toolkit): remove the
    # "# [gpu] " prefixes to reserve a GPU for GPU renderer plugins. Checked
    # uncommented by docker/validate-compose.sh.
    # [gpu] deploy:
    # [gpu]   resources:
    # [gpu]     reservations:
    # [gpu]       devices:
    # [gpu]         - driver: nvidia
    # [gpu]           count: 1
    # [gpu]           capabilities: [gpu]

  # ---- profile "lb": replicas behind nginx (gRPC over HTTP/2 + TLS) ----
  server-1:
    <<: *nerfvins-server
    profiles: [lb]
  server-2:
    <<: *nerfvins-server
    profiles: [lb]

  lb:
    image: ${NERFVINS_LB_IMAGE:-nerfvins/lb}:${NERFVINS_TAG:-latest}
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: lb
    profiles: [lb]
    init: true
    restart: unless-stopped
    environment:
      # One "host:port" per replica; nginx resolves them when it starts.
      NERFVINS_LB_BACKENDS: "server-1:50051 server-2:50051"
      NERFVINS_LB_LISTEN: "0.0.0.0:50051"
      NERFVINS_LB_WORKERS: "auto"
      # TLS towards clients (the deployment's certificate) and towards the
      # replicas (verified against the deployment's CA).
      NERFVINS_LB_TLS_CERT: /var/lib/nerfvins/secrets/server.crt
      NERFVINS_LB_TLS_KEY: /var/lib/nerfvins/secrets/server.key
      NERFVINS_LB_UPSTREAM_CA: /var/lib/nerfvins/secrets/ca.crt
      NERFVINS_LB_UPSTREAM_NAME: localhost
      NERFVINS_HEALTH_ARGS: "--tls --ca-file /var/lib/nerfvins/secrets/ca.crt --server-name localhost"
    volumes:
      - nerfvins-secrets:/var/lib/nerfvins/secrets:ro
    ports:
      - "${NERFVINS_LB_PORT:-50052}:50051"
    depends_on:
      server-1: {condition: service_healthy}
      server-2: {condition: service_healthy}
    healthcheck:
      test: ["CMD-SHELL", "nerfvins-health-probe --address 127.0.0.1:$${NERFVINS_LB_PORT_IN:-50051} --timeout 3 --quiet $$NERFVINS_HEALTH_ARGS"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s
    ulimits:
      nofile: {soft: 65536, hard: 65536}

volumes:
  nerfvins-results:
  nerfvins-secrets:
