// NeRF-VINS client library: what an AR app links to stream IMU and camera
// frames to a nerfvins-server and receive poses. No gRPC or protobuf types in
// this header (see nerfvins/client_proto.h for the raw-proto entry points).
// Installed with the package: find_package(NerfVins COMPONENTS client) gives
// NerfVins::client (examples/client_minimal builds against it).
//
//   ConnectOptions co;  co.address = "host:50051";  co.token = "...";
//   auto client = nerfvins::client::Client::Connect(co);
//   SessionOptions so;  so.camera = calib;  so.imu_noise = noise;
//   SessionCallbacks cb;  cb.on_pose = [](const PoseUpdate& p) { ... };  // on a reader thread
//   auto session = (*client)->OpenSession(so, cb);     // waits for the SessionInfo
//   session->PushImu(sample);                          // any thread; batched
//   session->PushImage(t_ns, pixels, w, h, 1, FrameEncoding::kJpeg);
//   Status final = session->Close();                    // SessionEnd, waits for the end
//
// The data types are the SDK's (installed with the package): ImuSample,
// ImuNoise and CameraCalibration (nerfvins/sdk/sensor_types.h), Camera
// (nerfvins/sdk/camera.h), SE3d / Sim3d (nerfvins/sdk/lie.h), Status /
// Result (nerfvins/sdk/status.h); the server uses the same definitions.
//
// Conventions are the API's (proto/nerfvins/v1/localization.proto): T_a_b
// poses (p_a = T_a_b p_b), int64 ns stamps, camera stamps in the camera clock
// (t_imu = t_cam + time_offset_s), covariance [orientation, position] with the
// orientation error as the local perturbation in the IMU frame.
//
// Threading: Push*/Flush/Close/Cancel may be called from any thread (writes
// are serialized; IMU samples are batched and flushed before every frame, so
// the stream stays in push order). Pushes block while the server applies
// backpressure (HTTP/2 flow control). Poses arrive on the session's reader
// thread: either through SessionCallbacks::on_pose or, without it, in a
// bounded queue read with PopPose (when it is full the reader waits, which
// in turn backpressures the server).
//
// Errors: every call returns a nerfvins::Status whose code is the gRPC code
// (nerfvins/sdk/status.h mirrors grpc::StatusCode) and whose message is the
// server's (e.g. "INVALID_ARGUMENT: frame at 123 ns: image is 100x240, ...").
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/sensor_types.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::client {

struct ConnectOptions {
  std::string address = "127.0.0.1:50051";  ///< host:port
  /// Bearer token sent as "authorization: Bearer <token>" on every call ("" = none).
  std::string token;
  /// Use TLS. With empty roots the system roots are used.
  bool tls = false;
  std::string tls_root_certs_pem;  ///< PEM contents (not a path)
  /// Name to verify in the server certificate instead of the address host ("" = the host).
  std::string tls_server_name;
  int max_message_bytes = 64 * 1024 * 1024;
  /// How long Connect waits for the channel to come up, s (<= 0: do not wait).
  double connect_timeout_s = 10.0;
};

/// Where a command-line client takes its bearer token from, in this order:
/// the first line of `token_file` that is neither blank nor a '#' comment
/// (trimmed), else `token_flag`, else $NERFVINS_TOKEN, else none (""). Giving
/// both a file and a flag is INVALID_ARGUMENT; an unreadable or empty file is
/// NOT_FOUND / INVALID_ARGUMENT naming it. `warnings` (may be null) receives
/// one line per risk: a token given on the command line (visible to every
/// user in ps), a token sent without TLS (`tls` = the connection's setting).
Result<std::string> ResolveBearerToken(const std::string& token_flag, const std::string& token_file,
                                       bool tls, std::vector<std::string>* warnings);

enum class TrackingState { kUnspecified = 0, kInitializing = 1, kTracking = 2, kLost = 3 };
const char* TrackingStateName(TrackingState s);

/// A PoseEstimate: the estimate at one processed frame.
struct PoseUpdate {
  int64_t t_ns = 0;  ///< camera stamp of the frame
  SE3d T_world_imu;
  std::optional<SE3d> T_map_imu;  ///< map sessions
  Vec3 v_world_imu = Vec3::Zero();
  Mat6 covariance = Mat6::Zero();  ///< [orientation, position]
  TrackingState tracking = TrackingState::kUnspecified;
  int num_features = 0;
  int num_slam_features = 0;
  int num_map_matches = 0;
  int64_t frames_dropped = 0;  ///< total so far in the session
  double latency_ms = 0;       ///< server side: frame receipt -> pose sent
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
};

/// IMU-rate mean-only prediction (SessionOptions::send_predicted_poses).
struct PredictedPoseUpdate {
  int64_t t_ns = 0;  ///< imu clock
  SE3d T_world_imu;
  std::optional<SE3d> T_map_imu;
};

struct SessionInfo {
  std::string session_id;
  std::string map_id;
  std::string renderer_plugin;
  std::string descriptor_plugin;
  std::string preset;
  std::string server_version;
  int frame_queue_capacity = 0;
  bool lossless = false;
};

/// The server's SessionEnded (after a graceful Close).
struct SessionSummary {
  std::string reason;
  int64_t frames_processed = 0;
  int64_t frames_dropped = 0;
};

/// A full initial state (like `nerfvins-run --init gt`).
struct InitialState {
  int64_t t_ns = 0;  ///< imu clock
  SE3d T_world_imu;
  Vec3 v_world_imu = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
  /// Empty, or 15 standard deviations [orientation, position, velocity, bg, ba].
  std::vector<double> sigmas;
};

struct SessionOptions {
  /// The calibration: camera + IMU noise, or the name of a server-side calibration.
  std::optional<CameraCalibration> camera;
  ImuNoise imu_noise;
  std::string calibration_name;
  /// Map session ("" = VIO only), with its alignment or the initial state in map coordinates.
  std::string map_id;
  std::optional<Sim3d> T_map_world;
  bool initial_state_in_map = false;
  /// Absent: static initialization from the IMU.
  std::optional<InitialState> initial_state;
  std::string preset;                    ///< "" = the server default
  std::string estimator_overrides_yaml;  ///< merged over the preset
  std::string renderer_plugin;           ///< honoured where the server allows it
  std::string descriptor_plugin;
  bool send_predicted_poses = false;
  /// Ask the server to process every frame (where it allows it).
  bool lossless = false;
  std::string client_name;
  /// IMU samples per message; samples are flushed earlier before every frame. [1, 10000].
  int imu_batch_size = 20;
  /// Poses buffered for PopPose when there is no on_pose callback. >= 1.
  int receive_queue_capacity = 256;
};

struct SessionCallbacks {
  /// Called on the session's reader thread, in order. Keep it short; pushing
  /// from it is fine, Close() from it does not wait for the end.
  std::function<void(const PoseUpdate&)> on_pose;
  std::function<void(const PredictedPoseUpdate&)> on_predicted_pose;
};

enum class FrameEncoding { kMono8, kRgb8, kJpeg, kPng };

/// An already encoded frame.
struct FrameData {
  int64_t t_ns = 0;  ///< camera clock
  FrameEncoding encoding = FrameEncoding::kMono8;
  int width = 0;  ///< required for raw encodings
  int height = 0;
  std::string data;
};

class Client;

class Session {
 public:
  ~Session();  ///< cancels the stream if it was not closed
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;

  const SessionInfo& info() const;

  Status PushImu(const ImuSample& sample);
  Status PushImu(const std::vector<ImuSample>& samples);
  Status PushFrame(const FrameData& frame);
  /// Encodes 8-bit pixels (channels 1 = grey, 3 = R,G,B; rows tightly packed)
  /// as `encoding` and pushes them. JPEG quality in [1, 100].
  Status PushImage(int64_t t_ns, const uint8_t* pixels, int width, int height, int channels,
                   FrameEncoding encoding, int jpeg_quality = 90);
  /// Sends the batched IMU samples now.
  Status Flush();

  /// The next pose (only without an on_pose callback); nullopt after
  /// `timeout` or once the stream is over and the queue is empty.
  std::optional<PoseUpdate> PopPose(std::chrono::milliseconds timeout);

  /// Sends SessionEnd (with `reason`), half-closes, waits for the server to
  /// end the stream and returns the final status (OK for a graceful end).
  Status Close(const std::string& reason = "");
  /// Cancels the stream (the server frees the session) and waits for the reader.
  void Cancel();

  bool done() const;
  /// OK while the stream runs; then the final status.
  Status final_status() const;
  /// Set once the server sent SessionEnded.
  std::optional<SessionSummary> summary() const;
  int64_t poses_received() const;
  int64_t frames_sent() const;

 private:
  friend class Client;
  struct Impl;
  explicit Session(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  friend Result<std::unique_ptr<Session>> OpenSessionImpl(Client& client,
                                                          const std::string& open_bytes,
                                                          const SessionCallbacks& callbacks,
                                                          int imu_batch_size,
                                                          int receive_queue_capacity);
};

struct SessionStatusInfo {
  std::string session_id;
  std::string client_name;
  std::string map_id;
  int frame_queue_depth = 0;
  int imu_queue_depth = 0;
  int64_t frames_processed = 0;
  int64_t frames_dropped = 0;
  double cpu_seconds = 0;
  double age_seconds = 0;
};

struct ServerStatusInfo {
  std::string server_version;
  double uptime_seconds = 0;
  int active_sessions = 0;
  int max_sessions = 0;
  int64_t sessions_total = 0;
  std::vector<SessionStatusInfo> sessions;
};

struct MapDescription {
  std::string id;
  std::string renderer_plugin;
  std::string descriptor_plugin;
  int num_keyframes = 0;
  std::string description;
};

struct PluginDescription {
  std::string name;
  std::string kind;  ///< "renderer" | "descriptor"
  std::string version;
  std::string description;
  unsigned abi_major = 0;  ///< the plugin ABI it was built against (nerfvins/plugin_abi.h)
  unsigned abi_minor = 0;
  std::string path;  ///< the library file on the server
};

class Client {
 public:
  /// Creates the channel and waits up to connect_timeout_s for it.
  /// UNAVAILABLE when the server cannot be reached in time.
  static Result<std::unique_ptr<Client>> Connect(const ConnectOptions& options);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// Opens a Localize stream, sends the SessionOpen and waits for the
  /// server's SessionInfo (or the error that ended the stream).
  Result<std::unique_ptr<Session>> OpenSession(const SessionOptions& options,
                                               SessionCallbacks callbacks = {});

  Result<ServerStatusInfo> GetStatus(double timeout_s = 10.0);
  Result<std::vector<MapDescription>> ListMaps(double timeout_s = 10.0);
  Result<std::vector<PluginDescription>> ListPlugins(double timeout_s = 30.0);

  const ConnectOptions& options() const;

 private:
  friend Result<std::unique_ptr<Session>> OpenSessionImpl(Client& client,
                                                          const std::string& open_bytes,
                                                          const SessionCallbacks& callbacks,
                                                          int imu_batch_size,
                                                          int receive_queue_capacity);
  struct Impl;
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace nerfvins::client
