# Variant with bearer-token authentication (tokens from a file, one per line).
listen: "127.0.0.1:0"
auth:
  token_file: server_tokens.example.txt
plugins:
  default_descriptor: ""
log_level: info
