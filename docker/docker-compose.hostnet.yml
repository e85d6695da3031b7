# Override for Docker hosts without a bridge network (dockerd --bridge none,
# as on our test machines; tools/scripts/docker_test.sh uses it): every
# container shares the host's network, so each server listens on a port of
# its own and nginx reaches the replicas on loopback.
#
#   docker-compose -f <docker-compose.yml without its `ports:`> -f docker/docker-compose.hostnet.yml \
#     --project-directory docker [--profile lb] up -d
# (host networking refuses port bindings, and docker-compose 1.29 cannot drop
# them in an override: tools/scripts/docker_test.sh writes that copy.)
#
# Ports on the host: nerfvins-server ${NERFVINS_PORT:-50051}, server-1 50061,
# server-2 50062, lb ${NERFVINS_LB_PORT:-50052}.
version: "3.9"

services:
  nerfvins-secrets:
    network_mode: host
  nerfvins-server:
    network_mode: host
    command: ["--config", "/etc/nerfvins/server.yaml", "--listen", "0.0.0.0:${NERFVINS_PORT:-50051}"]
    environment:
      NERFVINS_PORT_IN: "${NERFVINS_PORT:-50051}"
  server-1:
    network_mode: host
    command: ["--config", "/etc/nerfvins/server.yaml", "--listen", "0.0.0.0:50061"]
    environment:
      NERFVINS_PORT_IN: "50061"
  server-2:
    network_mode: host
    command: ["--config", "/etc/nerfvins/server.yaml", "--listen", "0.0.0.0:50062"]
    environment:
      NERFVINS_PORT_IN: "50062"
  lb:
    network_mode: host
    environment:
      NERFVINS_LB_BACKENDS: "127.0.0.1:50061 127.0.0.1:50062"
      NERFVINS_LB_LISTEN: "0.0.0.0:${NERFVINS_LB_PORT:-50052}"
      NERFVINS_LB_PORT_IN: "${NERFVINS_LB_PORT:-50052}"
