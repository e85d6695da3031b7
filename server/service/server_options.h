// Options of nerfvins-server (config/server.yaml) and their loader.
//
// YAML layout; every key is optional, keys map 1:1 onto the structs below,
// unknown keys are errors naming their key path. Relative paths in the file
// are resolved against the directory of the config file.
//
//   listen: "127.0.0.1:50051"     # host:port; a deployment opts into 0.0.0.0
//   tls: {cert_file: "", key_file: ""}          # both or neither (PEM)
//   auth: {tokens: [], token_file: ""}          # no token at all = auth disabled
//   max_sessions: 16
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
  AuthOptions auth;
  /// Concurrent sessions; more are refused with RESOURCE_EXHAUSTED. [1, 4096].
  int max_sessions = 16;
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

/// spdlog level names ("info" -> spdlog::level::info); INVALID_ARGUMENT otherwise.
Status CheckLogLevel(const std::string& level, const std::string& key);

}  // namespace nerfvins::service
