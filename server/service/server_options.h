// Options of nerfvins-server (config/server.yaml) and their loader.
//
// YAML layout; every key is optional, keys map 1:1 onto the structs below,
// unknown keys are errors naming their key path. Relative paths in the file
// are resolved against the directory of the config file.
//
//   listen: "127.0.0.1:50051"     # host:port; a deployment opts into 0.0.0.0
//   tls: {cert_file: "", key_file: ""}          # both or neither (PEM)
//   insecure: false                # plaintext on a non-loopback address needs this
//   auth:                          # no token at all = auth disabled
//     tokens: []
//     token_file: ""
//     min_token_length: 16         # shorter tokens are a config error
//     public_health: true          # grpc.health.v1 answers without a token
//     public_reflection: false     # server reflection answers without a token
//     max_failures_per_minute: 30  # failed token checks per peer address, then refused
//   max_sessions: 16
//   limits:                        # what one client may hold or send (issue 17)
//     open_timeout_s: 5            # a stream must send SessionOpen within this
//     idle_timeout_s: 60           # an open session with no input for this long ends
//     max_sessions_per_peer: 0     # concurrent sessions per client IP address (0 = no cap)
//     max_sessions_per_token: 0    # concurrent sessions per bearer token (0 = no cap)
//     not_serving_when_full: false # health says NOT_SERVING while no session slot is free
//     max_image_pixels: 16777216   # calibrations and JPEG/PNG frames larger than this are refused
//     slow_reader: end             # outbox full: end (RESOURCE_EXHAUSTED) | drop_oldest (poses)
//     slow_reader_timeout_s: 10    # slow_reader end: how long the outbox may stay full
//   client_overrides:              # SessionOpen.estimator_overrides_yaml
//     allowed_keys: [...]          # key paths clients may set ("tracker.*", "*"); [] = none
//   max_message_bytes: 16777216
//   keepalive: {time_s: 30, timeout_s: 10, permit_without_calls: true}
//   queues: {frames: 2, imu_samples: 4000, responses: 64}
//   lossless: false                # every session processes every frame
//   allow_client_lossless: true    # SessionOpen.lossless is honoured
//   allow_predicted_poses: true    # SessionOpen.send_predicted_poses is honoured
//   plugins:                       # PluginHostOptions keys + the two below
//     search_dirs: []
//     use_env_path: true
//     use_default_dir: true
//     required_abi_minor: <NV_ABI_MINOR>
//     default_descriptor: orb      # descriptor of map sessions ("" = the preset's map.descriptor)
//     allow_client_choice: false   # SessionOpen.plugins is honoured
//   maps:
//     dir: ""                      # one sub-folder per map (docs/MAP_FORMAT.md)
//     overrides:                   # per map id
//       <map_id>: {renderer: "", descriptor: ""}
//   estimator:
//     presets_dir: estimator       # <presets_dir>/<name>.yaml (estimator/options.h)
//     default_preset: ""           # "" = the built-in EstimatorOptions defaults
//   calibrations:                  # named server-side calibrations
//     <name>: {camchain: path, imu: path, camera: cam0}
//   shutdown_deadline_s: 5
//   log_level: info                # trace | debug | info | warn | error | critical | off
//
// Everything that can be checked without a client is checked at start
// (ServerOptions::Validate for values, PrepareServerResources in server.h for
// files, calibrations, presets and plugins), so a bad config stops the server
// at start with the key named, never later.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/plugin_host/plugin_host.h"

namespace nerfvins::service {

struct TlsOptions {
  /// PEM certificate chain and private key of the server. Both empty: the
  /// server listens without TLS (plaintext). One without the other is an error.
  std::string cert_file;
  std::string key_file;
  bool enabled() const { return !cert_file.empty(); }
};

struct AuthOptions {
  /// Accepted bearer tokens ("authorization: Bearer <token>" metadata).
  std::vector<std::string> tokens;
  /// A file with one token per line ('#' comments and blank lines skipped);
  /// its tokens are added to `tokens`. "" = none.
  std::string token_file;
  /// Every token (inline or from the file) has at least this many
  /// characters. [8, 4096].
  int min_token_length = 16;
  /// grpc.health.v1 answers without a token (load balancers and container
  /// health checks probe it). false: it needs the token like everything else.
  bool public_health = true;
  /// Server reflection answers without a token. false (default): with auth
  /// on, reflection needs the token.
  bool public_reflection = false;
  /// Failed token checks allowed per peer address and minute (token bucket);
  /// beyond it every call from that address is refused with
  /// RESOURCE_EXHAUSTED until the bucket refills. [1, 100000].
  int max_failures_per_minute = 30;
};

struct KeepaliveOptions {
  /// Interval of server-side HTTP/2 keepalive pings, s. > 0.
  double time_s = 30.0;
  /// How long to wait for the ping ack before closing the connection, s. > 0.
  double timeout_s = 10.0;
  /// Accept client keepalive pings on connections without active calls.
  bool permit_without_calls = true;
};

struct QueueOptions {
  /// Frames queued per session; when the worker falls behind the oldest
  /// queued frame is dropped (latest-wins), counted in frames_dropped. >= 1.
  int frames = 2;
  /// IMU samples queued per session. When full the server stops reading the
  /// stream (HTTP/2 flow control pushes back on the client); IMU is never
  /// dropped. >= 16.
  int imu_samples = 4000;
  /// Responses queued per session for a client that reads slowly; when full
  /// the worker waits (pose estimates) or skips (predicted poses). >= 4.
  int responses = 64;
};

/// What one client may hold or send (issue 17: one client must never crash,
/// lock or starve the server).
struct LimitOptions {
  /// A stream must send its SessionOpen within this long, or it ends with
  /// DEADLINE_EXCEEDED and frees its slot, s. (0, 3600].
  double open_timeout_s = 5.0;
  /// An open session that receives no message for this long ends with
  /// DEADLINE_EXCEEDED, s. (0, 86400]. (Time spent paused by backpressure
  /// does not count.)
  double idle_timeout_s = 60.0;
  /// Concurrent sessions per peer IP address / per bearer token. 0 = no cap;
  /// else [1, max_sessions]. Beyond: RESOURCE_EXHAUSTED.
  int max_sessions_per_peer = 0;
  int max_sessions_per_token = 0;
  /// Health reports NOT_SERVING while all max_sessions slots are taken (a
  /// load balancer then sends new clients elsewhere).
  bool not_serving_when_full = false;
  /// Largest image, width * height: a calibration above it is refused at
  /// open, a JPEG/PNG whose header says more is refused before decoding.
  /// [1, 268435456].
  int64_t max_image_pixels = 16 * 1024 * 1024;
  /// When a session's outgoing queue (queues.responses) is full because the
  /// client does not read: "end" waits up to slow_reader_timeout_s, then ends
  /// the session with RESOURCE_EXHAUSTED; "drop_oldest" drops the oldest
  /// queued pose (counted) and never waits.
  std::string slow_reader = "end";
  /// s, (0, 3600].
  double slow_reader_timeout_s = 10.0;
};

/// Which estimator options a client may set with SessionOpen.estimator_overrides_yaml
/// (server/service/override_policy.h).
struct ClientOverrideOptions {
  /// Dotted key paths ("tracker.num_features"), a section wildcard
  /// ("tracker.*") or "*" (every key). [] = clients may set nothing. The
  /// default is a short list of keys whose every valid value is cheap.
  std::vector<std::string> allowed_keys = DefaultAllowedOverrideKeys();
  static std::vector<std::string> DefaultAllowedOverrideKeys();
};

struct PluginOptions {
  PluginHostOptions host;
  /// Descriptor plugin of map sessions unless a map override or (where
  /// allowed) the client names another. "" = none: the preset's
  /// map.descriptor (the rule of server/session/session_opener.h).
  std::string default_descriptor = "orb";
  /// Whether SessionOpen.plugins may choose the renderer / descriptor.
  bool allow_client_choice = false;
};

struct MapOverride {
  std::string renderer;    ///< "" = the renderer named in map.yaml
  std::string descriptor;  ///< "" = plugins.default_descriptor
};

struct MapOptions {
  /// Directory with one folder per map. "" = no maps (VIO sessions only).
  std::string dir;
  /// Per map id.
  std::map<std::string, MapOverride> overrides;
};

struct EstimatorPresetOptions {
  /// Directory of estimator presets <name>.yaml. "" = no presets.
  std::string presets_dir;
  /// Preset of sessions that name none; "" = built-in EstimatorOptions defaults.
  std::string default_preset;
};

struct NamedCalibration {
  std::string camchain;  ///< Kalibr camchain(-imucam) YAML
  std::string imu;       ///< Kalibr IMU YAML
  std::string camera = "cam0";
};

struct ServerOptions {
  /// host:port to listen on; port 0 picks a free port (see LocalizationServer::port()).
  std::string listen = "127.0.0.1:50051";
  TlsOptions tls;
  /// Plaintext (no tls) on an address other than loopback is refused unless
  /// this is true; the server then warns loudly at start.
  bool insecure = false;
  AuthOptions auth;
  /// Concurrent sessions; more are refused with RESOURCE_EXHAUSTED. [1, 4096].
  int max_sessions = 16;
  LimitOptions limits;
  ClientOverrideOptions client_overrides;
  /// Largest message received or sent, bytes. [4096, 1 GiB].
  int max_message_bytes = 16 * 1024 * 1024;
  KeepaliveOptions keepalive;
  QueueOptions queues;
  /// Every session processes every frame (backpressure instead of drops).
  bool lossless = false;
  /// SessionOpen.lossless is honoured.
  bool allow_client_lossless = true;
  /// SessionOpen.send_predicted_poses is honoured.
  bool allow_predicted_poses = true;
  PluginOptions plugins;
  MapOptions maps;
  EstimatorPresetOptions estimator;
  std::map<std::string, NamedCalibration> calibrations;
  /// After SIGTERM/SIGINT, streams get this long to end before they are cancelled, s. > 0.
  double shutdown_deadline_s = 5.0;
  std::string log_level = "info";

  /// Checks values (not files). Messages name the key path and the rule.
  Status Validate() const;
};

/// Parses YAML text; relative paths are resolved against `base_dir` ("" =
/// leave them as given). Errors name `origin` and the key path. The result is
/// validated.
Result<ServerOptions> ParseServerOptions(const std::string& yaml_text, const std::string& origin,
                                         const std::string& base_dir);
/// Reads a config file (relative paths resolve against its directory).
Result<ServerOptions> LoadServerOptions(const std::string& path);

/// All tokens: auth.tokens plus the lines of auth.token_file. Errors name the
/// file and line.
Result<std::vector<std::string>> LoadTokens(const AuthOptions& auth);

/// `listen` split into host and port; INVALID_ARGUMENT naming `listen` for an
/// empty host (":50051"), a bad port, or a host that is neither an IPv4
/// address, a bracketed IPv6 address nor a host name.
struct ListenAddress {
  std::string host;
  int port = 0;
  /// 127.0.0.0/8, [::1] or "localhost".
  bool loopback() const;
};
Result<ListenAddress> ParseListenAddress(const std::string& listen);

/// spdlog level names ("info" -> spdlog::level::info); INVALID_ARGUMENT otherwise.
Status CheckLogLevel(const std::string& level, const std::string& key);

}  // namespace nerfvins::service
