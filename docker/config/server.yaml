# nerfvins-server configuration inside the container (docker/Dockerfile copies
# it to /etc/nerfvins/server.yaml; docker-compose.yml mounts docker/config/
# read-only at /etc/nerfvins, so edit this file or point NERFVINS_CONFIG_DIR at
# a folder with your own server.yaml). Keys: server/service/server_options.h.
#
# Relative paths resolve against /etc/nerfvins (this file's folder), so a
# token file or TLS certificates can sit beside it.

listen: "0.0.0.0:50051"      # all interfaces of the container; publish the port in compose

tls:                         # e.g. cert_file: tls/server.crt, key_file: tls/server.key
  cert_file: ""
  key_file: ""

auth:                        # e.g. token_file: tokens.txt (one token per line)
  tokens: []
  token_file: ""

max_sessions: 16
max_message_bytes: 16777216

keepalive:
  time_s: 30
  timeout_s: 10
  permit_without_calls: true

queues:
  frames: 2
  imu_samples: 4000
  responses: 64

lossless: false
allow_client_lossless: true
allow_predicted_poses: true

plugins:
  search_dirs: []            # the image's plugins are found next to the binary:
  use_env_path: true         #   /opt/nerfvins/bin/../lib/nerfvins/plugins
  use_default_dir: true
  default_descriptor: orb
  allow_client_choice: false

maps:
  dir: /data/maps            # the maps volume (read-only); one folder per map
  overrides: {}

estimator:
  presets_dir: /opt/nerfvins/share/nerfvins/config/estimator   # config/estimator of the repository
  default_preset: ""

calibrations: {}

shutdown_deadline_s: 5       # docker-compose.yml gives the container 15 s to stop
log_level: info
