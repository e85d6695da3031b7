// SessionPipeline: the ONE place where a server session uses the estimator.
//
// A session feeds its stream through this class in arrival order: IMU
// samples (AddImu) and decoded camera frames (AddFrame); it asks for IMU-rate
// mean-only predictions (Predict). Everything else in server/service is
// transport, queues and conversion.
//
// Every session runs a nerfvins::estimator::Localizer (server/estimator/
// localizer.h), opened by session::OpenSession (server/session/
// session_opener.h, from ResolveSessionOpen): the MSCKF estimator, plus for
// map sessions (a map id in SessionOpen) the NeRF-VINS map update (the map
// worker renders the map beside the camera and matches; the estimator fuses:
// DESIGN.md "Estimator" steps 1-4) with the session's renderer and descriptor
// plugin instances and its alignment T_map_world (Sim(3)). The map worker's
// render + match is the session's second thread (queue of one job, latest
// wins) unless the preset sets map.synchronous.
//
// Outputs for map sessions carry T_map_imu = T_map_world * T_world_imu
// (Sim3d * SE3d: the rotation R_map_world R_world_imu, the position
// s R_map_world p_world_imu + p_map_world).
//
// Thread-compatible: one caller at a time (the session's worker thread).
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/estimator.h"
#include "server/estimator/localizer.h"
#include "server/estimator/options.h"
#include "server/sensor/types.h"
#include "server/service/conversions.h"

namespace nerfvins::service {

struct PipelineConfig {
  /// The session's Localizer (session::OpenSession), initial state applied
  /// and, for map sessions, its map aligned.
  std::unique_ptr<estimator::Localizer> localizer;
};

/// The estimate for one frame.
struct PipelineOutput {
  estimator::EstimatorOutput estimate;
  std::optional<SE3d> T_map_imu;  ///< map sessions
  int num_map_matches = 0;        ///< map matches fused for this frame
};

struct PipelinePrediction {
  estimator::PredictedPose predicted;
  std::optional<SE3d> T_map_imu;
};

class SessionPipeline {
 public:
  /// Takes the opened Localizer. INVALID_ARGUMENT without one.
  static Result<std::unique_ptr<SessionPipeline>> Create(PipelineConfig config);

  /// One IMU sample (stamps strictly increasing, checked by the caller).
  /// DATA_LOSS means the estimator saw a gap above propagator.max_imu_gap_s and
  /// reset itself (it re-initializes): not fatal, the caller logs it.
  Status AddImu(const ImuSample& sample);

  /// One frame: CV_8UC1 or CV_8UC3 (RGB) of the calibration's size, stamped
  /// in the camera clock (strictly increasing).
  Result<PipelineOutput> AddFrame(int64_t t_ns, const cv::Mat& image);

  /// Mean-only pose at imu time t_ns (>= the filter time). FAILED_PRECONDITION
  /// while not initialized.
  Result<PipelinePrediction> Predict(int64_t t_imu_ns) const;

  bool initialized() const { return localizer_->estimator().initialized(); }
  bool is_map_session() const { return T_map_world_.has_value(); }
  const CameraCalibration& calibration() const { return localizer_->estimator().calibration(); }
  const estimator::EstimatorOptions& options() const { return localizer_->estimator().options(); }
  /// Map update counters (zeros for VIO sessions).
  estimator::MapStats map_stats() const { return localizer_->map_stats(); }

 private:
  SessionPipeline(std::unique_ptr<estimator::Localizer> loc, std::optional<Sim3d> T_map_world)
      : localizer_(std::move(loc)), T_map_world_(T_map_world) {}
  std::optional<SE3d> ToMap(const SE3d& T_world_imu) const;

  std::unique_ptr<estimator::Localizer> localizer_;
  std::optional<Sim3d> T_map_world_;
};

}  // namespace nerfvins::service
