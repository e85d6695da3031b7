# nerfvins-server configuration inside the container (docker/Dockerfile copies
# it to /etc/nerfvins/server.yaml; docker-compose.yml mounts docker/config/
# read-only at /etc/nerfvins, so edit this file or point NERFVINS_CONFIG_DIR at
# a folder with your own server.yaml). Keys: server/service/server_options.h.
#
# Relative paths resolve against /etc/nerfvins (this file's folder).
#
# Secure by default (issue 17): TLS and bearer-token auth are on. The
# certificate, its key and the token are made on first start by
# docker/secrets-init.sh (compose service nerfvins-secrets) in the volume
# mounted at /var/lib/nerfvins/secrets; nothing secret is in the image or the
# repository. Plaintext needs an explicit `insecure: true` (and the server
# warns loudly).

listen: "0.0.0.0:50051"      # all interfaces of the container; publish the port in compose

tls:
  cert_file: /var/lib/nerfvins/secrets/server.crt
  key_file: /var/lib/nerfvins/secrets/server.key
insecure: false

auth:
  tokens: []
  token_file: /var/lib/nerfvins/secrets/tokens.txt
  min_token_length: 32
  public_health: true        # the container health check and load balancers probe it
  public_reflection: false   # reflection needs the token
  max_failures_per_minute: 30

max_sessions: 16
limits:
  open_timeout_s: 5
  idle_timeout_s: 60
  max_sessions_per_peer: 0   # behind the lb profile every session comes from nginx
  max_sessions_per_token: 0
  not_serving_when_full: false
  max_image_pixels: 16777216
  slow_reader: end
  slow_reader_timeout_s: 10
client_overrides:
  allowed_keys: [tracker.num_features, tracker.fast_threshold, msckf.pixel_sigma,
                 slam.max_features, zupt.enabled]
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
