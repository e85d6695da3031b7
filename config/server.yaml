# nerfvins-server configuration (keys: server/service/server_options.h).
# Relative paths are relative to this file's folder.
#
#   nerfvins-server --config config/server.yaml [--listen 0.0.0.0:50051] [--log-level info]

listen: "127.0.0.1:50051"   # loopback only; a deployment opts into 0.0.0.0:50051

tls:                         # both or neither (PEM); without them the server is plaintext
  cert_file: ""              # --check-config loads both and checks that they match
  key_file: ""
insecure: false              # plaintext on a non-loopback address needs true (and warns loudly)

auth:                        # bearer tokens ("authorization: Bearer <token>"); none = auth disabled
  tokens: []
  token_file: ""
  min_token_length: 16       # shorter tokens are a config error (openssl rand -hex 32)
  public_health: true        # grpc.health.v1 answers without a token (probes, load balancers)
  public_reflection: false   # server reflection needs the token when auth is on
  max_failures_per_minute: 30  # failed token checks per client address; then RESOURCE_EXHAUSTED

max_sessions: 16             # more are refused with RESOURCE_EXHAUSTED
limits:                      # what one client may hold or send
  open_timeout_s: 5          # SessionOpen within this, or DEADLINE_EXCEEDED (the slot is freed)
  idle_timeout_s: 60         # an open session without input for this long ends (DEADLINE_EXCEEDED)
  max_sessions_per_peer: 0   # per client IP address (0 = no cap; behind a proxy all share one)
  max_sessions_per_token: 0  # per bearer token (0 = no cap)
  not_serving_when_full: false  # health NOT_SERVING while every slot is taken
  max_image_pixels: 16777216 # calibrations / JPEG / PNG headers above this are refused before decoding
  slow_reader: end           # outbox full (client not reading): end | drop_oldest (poses)
  slow_reader_timeout_s: 10  # `end`: RESOURCE_EXHAUSTED after the outbox stayed full this long
client_overrides:            # SessionOpen.estimator_overrides_yaml; every value is also range-checked
  allowed_keys: [tracker.num_features, tracker.fast_threshold, tracker.min_pixel_distance,
                 tracker.histogram, msckf.pixel_sigma, slam.max_features, slam.pixel_sigma,
                 propagator.gyro_noise_multiplier, propagator.accel_noise_multiplier,
                 propagator.gyro_walk_multiplier, propagator.accel_walk_multiplier,
                 zupt.enabled]   # the default list; "tracker.*" = a section, "*" = everything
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
