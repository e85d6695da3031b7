# nerfvins-server configuration (keys: server/service/server_options.h).
# Relative paths are relative to this file's folder.
#
#   nerfvins-server --config config/server.yaml [--listen 0.0.0.0:50051] [--log-level info]

listen: "127.0.0.1:50051"   # loopback only; a deployment opts into 0.0.0.0:50051

tls:                         # both or neither (PEM); without them the server is plaintext
  cert_file: ""
  key_file: ""

auth:                        # bearer tokens ("authorization: Bearer <token>"); none = auth disabled
  tokens: []
  token_file: ""

max_sessions: 16             # more are refused with RESOURCE_EXHAUSTED
max_message_bytes: 16777216  # 16 MiB: a 1280x720 RGB8 frame is 2.7 MB

keepalive:
  time_s: 30
  timeout_s: 10
  permit_without_calls: true

queues:                      # per session
  frames: 2                  # latest-wins beyond this (drops are reported)
  imu_samples: 4000          # 10 s at 400 Hz; when full the server stops reading (backpressure)
  responses: 64

lossless: false              # true: every frame of every session is processed (no drops)
allow_client_lossless: true  # SessionOpen.lossless is honoured
allow_predicted_poses: true  # SessionOpen.send_predicted_poses is honoured

plugins:
  search_dirs: []            # then $NERFVINS_PLUGIN_PATH, then <bin>/../lib/nerfvins/plugins
  use_env_path: true
  use_default_dir: true
  default_descriptor: orb    # descriptor of map sessions
  allow_client_choice: false # SessionOpen.plugins is honoured

maps:
  dir: ""                    # a folder of map folders (docs/MAP_FORMAT.md); "" = VIO sessions only
  overrides: {}              # <map_id>: {renderer: <name>, descriptor: <name>}

estimator:
  presets_dir: estimator     # config/estimator/<name>.yaml
  default_preset: ar_table   # config/estimator/ar_table.yaml ("" = the built-in defaults)

calibrations: {}             # <name>: {camchain: kalibr_camchain.yaml, imu: kalibr_imu.yaml, camera: cam0}

shutdown_deadline_s: 5
log_level: info
