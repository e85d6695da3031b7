# Variant with bearer-token authentication (tokens from a file, one per line).
# The token file is not in the repository: make it (and a CA + certificate)
# with
#   docker/secrets-init.sh --dir config/secrets
# (config/secrets/ is git-ignored). Tokens must have auth.min_token_length
# characters (`openssl rand -hex 32` makes one).
listen: "127.0.0.1:0"
auth:
  token_file: secrets/tokens.txt
plugins:
  default_descriptor: ""
log_level: info
