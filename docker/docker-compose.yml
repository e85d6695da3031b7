# NeRF-VINS localization server deployment (see docker/README.md).
#
#   docker-compose -f docker/docker-compose.yml up -d --build               # one server on :50051
#   docker-compose -f docker/docker-compose.yml --profile lb up -d --build  # + 3 replicas behind nginx on :50052
#   docker-compose -f docker/docker-compose.yml -f docker/docker-compose.jetson.yml up -d   # NVIDIA Jetson
#
# Volumes: maps (read-only) from $NERFVINS_MAPS_DIR (default docker/maps),
# the server config (read-only) from $NERFVINS_CONFIG_DIR (default
# docker/config, which holds server.yaml), and a named volume for results at
# /data/results (writable by the container user, uid 10001).
# Checked by docker/validate-compose.sh (docker-compose config, both profiles).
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
    - nerfvins-results:/data/results
  healthcheck:
    test: ["CMD-SHELL", "nerfvins-health-probe --address 127.0.0.1:50051 --timeout 3 --quiet"]
    interval: 10s
    timeout: 5s
    retries: 3
    start_period: 30s
  stop_grace_period: 15s      # > shutdown_deadline_s of server.yaml
  ulimits:
    nofile: {soft: 65536, hard: 65536}

services:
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

  # ---- profile "lb": replicas behind nginx (gRPC over HTTP/2) ----
  server-1:
    <<: *nerfvins-server
    profiles: [lb]
  server-2:
    <<: *nerfvins-server
    profiles: [lb]
  server-3:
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
      NERFVINS_LB_BACKENDS: "server-1:50051 server-2:50051 server-3:50051"
      NERFVINS_LB_LISTEN: "0.0.0.0:50051"
      NERFVINS_LB_WORKERS: "auto"
    ports:
      - "${NERFVINS_LB_PORT:-50052}:50051"
    depends_on:
      server-1: {condition: service_healthy}
      server-2: {condition: service_healthy}
      server-3: {condition: service_healthy}
    healthcheck:
      test: ["CMD-SHELL", "nerfvins-health-probe --address 127.0.0.1:50051 --timeout 3 --quiet"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 10s
    ulimits:
      nofile: {soft: 65536, hard: 65536}

volumes:
  nerfvins-results:
