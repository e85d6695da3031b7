// `nerfvins-client stream`: streams an EuRoC/ASL dataset to a server as a
// device would, and writes the returned poses as a TUM trajectory.
//
// The stream is the one `nerfvins-run` (tools/run/run.h) feeds its
// estimator, so a lossless session reproduces `nerfvins-run` exactly:
//   * the IMU starts at the last sample at or before the initial state (--init
//     gt), or `static_imu_lookback_s` before the first frame's imu time
//     (--init static; nerfvins-run uses 3 x initializer.window_s = 3 s with the
//     default options);
//   * before the frame stamped t_cam: every IMU sample up to and including the
//     first one at or after t_imu = t_cam + time_offset (IMU ahead of frames,
//     timestamp order); then the frame; the stream ends with the last frame;
//   * frames are read as 8-bit grey (cv::IMREAD_GRAYSCALE, as nerfvins-run
//     reads them) unless `color` is set.
// `realtime` paces the messages at the sensor clock (the first message at
// t = 0); otherwise it sends as fast as the server accepts (HTTP/2
// backpressure).
//
// --init gt sends PickGroundTruthInitialState (the same state as
// `nerfvins-run --init gt`); --init static sends none (the server initializes
// from the IMU).
//
// Output: TUM with the 12 ov_eval covariance columns (WriteTumTrajectory of
// server/sensor/io.h), one line per received pose whose tracking state is not
// INITIALIZING, stamped at the imu time t_cam + time_offset (seconds), as
// nerfvins-run writes them.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "nerfvins/client.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/io.h"

namespace nerfvins::client {

enum class InitMode { kGroundTruth, kStatic };

struct StreamOptions {
  ConnectOptions connect;
  std::string dataset_dir;  ///< ASL folder (holds mav0/)
  /// Kalibr camchain + IMU YAML; "" = <dataset>/kalibr_imucam_chain.yaml and
  /// <dataset>/kalibr_imu_chain.yaml.
  std::string camchain_path;
  std::string imu_calib_path;
  /// A server-side calibration name instead of the files.
  std::string calibration_name;
  InitMode init = InitMode::kGroundTruth;
  std::string map_id;
  /// T_map_world of a map session with --init static: "identity",
  /// "x y z qx qy qz qw [s]" or a file holding that line
  /// (ReadSim3dArgument). Required then: the session's
  /// world (gravity-aligned, yaw from the initializer) is not the map's, and
  /// no map-based initialization exists yet. With --init gt the state is in
  /// the map's world and this must be empty.
  std::string map_alignment;
  bool realtime = false;
  FrameEncoding encoding = FrameEncoding::kPng;
  /// Send colour images as they are (RGB8 / colour PNG / JPEG) instead of grey.
  bool color = false;
  /// --init static: seconds of IMU before the first frame's imu time.
  double static_imu_lookback_s = 3.0;
  int jpeg_quality = 90;
  std::string preset;
  std::string estimator_overrides_yaml;
  bool lossless = false;
  bool predicted_poses = false;
  int imu_batch_size = 20;
  /// Stop after this many frames (0 = all).
  int max_frames = 0;
  std::string out_path;  ///< TUM output ("" = none)
  std::string client_name = "nerfvins-client stream";
  /// Live status line period, s (0 = no status line).
  double status_period_s = 0.5;

  Status Validate() const;
};

struct StreamSummary {
  SessionInfo info;
  int64_t frames_sent = 0;
  int64_t imu_sent = 0;
  int64_t poses_received = 0;
  int64_t frames_dropped = 0;  ///< as the server reported
  double mean_latency_ms = 0;
  double max_latency_ms = 0;
  /// Map sessions: poses whose frame fused map matches, the mean number of
  /// matches over those, and their rate over the stream's sensor time.
  int64_t poses_with_map_matches = 0;
  double mean_map_matches = 0;
  double map_update_rate_hz = 0;
  double seconds = 0;
  std::vector<StampedPose> trajectory;  ///< what was written to out_path
};

/// The initial state of `nerfvins-run --init gt`: GroundTruthStartOf
/// (server/sensor/initial_state.h) over the frames' imu times (t_cam +
/// time_offset), i.e. the state of the first frame that has one within the
/// IMU's range (BuildStreamOrder leaves the earlier frames out); its pose,
/// velocity and biases. NOT_FOUND without ground truth.
Result<InitialState> PickGroundTruthInitialState(const AslDataset& dataset, double time_offset_s);

/// One message of the stream: an IMU sample or a frame (indices into the dataset).
struct StreamEvent {
  int64_t t_imu_ns = 0;  ///< imu clock (frames: t_cam + time_offset)
  bool is_frame = false;
  size_t index = 0;
};

/// The messages in the order described above. `initial_state_t_ns` is the
/// initial state's time (--init gt) or negative (--init static); with it,
/// frames before that time are left out. max_frames 0 = all (counted over the
/// dataset's frames, the left-out ones included). INVALID_ARGUMENT when the
/// IMU starts after the initial state.
Result<std::vector<StreamEvent>> BuildStreamOrder(const AslDataset& dataset, double time_offset_s,
                                                  int64_t initial_state_t_ns,
                                                  double static_imu_lookback_s, int max_frames);

/// Runs the stream (progress and the status line on `log`). Errors carry the
/// server's gRPC status (code and message).
Result<StreamSummary> RunStream(const StreamOptions& options, std::ostream& log);

}  // namespace nerfvins::client
