# Deterministic variant: every frame of every session is processed, so a
# stream reproduces `nerfvins-run` exactly (tests/e2e/service). Loopback only,
# any free port (use --port-file to learn it).
listen: "127.0.0.1:0"
lossless: true
max_sessions: 4
plugins:
  use_env_path: false
  default_descriptor: ""
estimator:
  presets_dir: estimator
log_level: warn
