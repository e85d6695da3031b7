// The visual-inertial estimator: an OpenVINS-class monocular MSCKF
// (Mourikis & Roumeliotis 2007; Geneva et al. 2020) with FEJ, SLAM features,
// static / given-state initialization, optional ZUPT, and the map update of
// NeRF-VINS (Katragadda et al. 2023, sec. III-C; map_update.h): bearings of
// tracked points from known, not-estimated camera poses (rendered views of a
// prior map) and 2D-3D constraints to known map points.
//
// Conventions: state.h (error state; the output covariance is
// [orientation, position] with R_true = R_est Exp(dtheta), dtheta in imu, and
// p_true - p_est in world), DESIGN.md frames (world z up, g = -9.81 z),
// t_imu = t_cam + time_offset. Stamps are int64 ns; the filter computes in
// seconds relative to the first IMU sample.
//
// Per image (AddImage / AddFeatureObservations), in this order:
//   1. track the image into the feature database (KLT front end);
//   2. initialize if needed (static detector, or InitializeFromState before);
//   3. propagate the IMU state to t_cam + time_offset (RK4 mean, Phi, Q);
//   4. ZUPT if enabled and still (then the image is not cloned);
//   5. clone the IMU pose (stochastic cloning; with time-offset Jacobian);
//   6. MSCKF update with the tracks lost in this image and the tracks seen by
//      the oldest clone when the window is full (minus SLAM candidates);
//   7. SLAM update of the SLAM features seen in this image (after the
//      track-drift process noise, slam.pixel_drift_sigma); delayed
//      initialization of long tracks up to slam.max_features; removal of lost
//      SLAM features;
//   8. marginalize the oldest clone when the window holds more than
//      state.max_clones (re-anchoring its SLAM features to the newest clone).
// Map sessions (the Localizer, localizer.h) then apply the map results that
// arrived (ApplyMapObservations, to the clone they were rendered for) and
// compose the output once (ProcessImage + Output).
//
// Thread-compatible: one caller at a time (the service serializes calls).
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/estimator/feature_update.h"
#include "server/estimator/frontend/tracker.h"
#include "server/estimator/initializer.h"
#include "server/estimator/map_update.h"
#include "server/estimator/msckf_update.h"
#include "server/estimator/options.h"
#include "server/estimator/slam_features.h"
#include "server/estimator/state.h"
#include "server/estimator/zupt.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

enum class TrackingState { kInitializing = 0, kTracking = 1, kLost = 2 };
const char* TrackingStateName(TrackingState s);

/// Time of each stage of one image, ms.
struct StageTimes {
  double tracking = 0;         ///< front end (KLT)
  double propagation = 0;      ///< IMU propagation + cloning (+ ZUPT)
  double msckf = 0;            ///< MSCKF update
  double slam = 0;             ///< SLAM update, initialization and removal
  double marginalization = 0;  ///< clone marginalization and re-anchoring
  double total = 0;            ///< the whole call
  double update() const { return msckf + slam; }
};

/// Wall-clock time (what a caller waits) and the thread's CPU time (the
/// compute cost, insensitive to other processes sharing the cores).
struct StageTimings {
  StageTimes wall_ms;
  StageTimes cpu_ms;
};

struct FeatureCounts {
  int tracked = 0;           ///< features observed in this image
  int msckf_candidates = 0;  ///< tracks offered to the MSCKF update
  int msckf_used = 0;        ///< tracks that entered it
  int msckf_rows = 0;        ///< rows after nullspace projection
  int chi2_rejected = 0;     ///< MSCKF + SLAM observations rejected by the gate
  /// Map views left out of a KLT track by the per-view gate (the track was
  /// used with the rest; MsckfUpdater::ProcessTrack).
  int map_views_rejected = 0;
  int slam = 0;  ///< SLAM features in the state after this image
  int slam_updated = 0;
  int slam_initialized = 0;
  int clones = 0;
};

/// The estimate at one image.
struct EstimatorOutput {
  int64_t t_ns = 0;  ///< image stamp (camera clock)
  TrackingState tracking = TrackingState::kInitializing;
  SE3d T_world_imu;  ///< pose at t_ns + time_offset
  Vec3 v_world_imu = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
  /// [dtheta(3), dp(3)] covariance (state.h convention).
  Mat6 pose_covariance = Mat6::Zero();
  double time_offset_s = 0;
  FeatureCounts features;
  StageTimings timings;
  bool zupt = false;    ///< a zero-velocity update was applied at this image
  std::string message;  ///< e.g. why the initializer is still waiting
};

/// Mean-only IMU-rate prediction.
struct PredictedPose {
  int64_t t_ns = 0;  ///< imu clock
  SE3d T_world_imu;
  Vec3 v_world_imu = Vec3::Zero();
};

/// A feature measurement from an external front end (normalized coordinates).
struct FeatureMeasurement {
  FeatureId id = 0;
  Vec2 xy = Vec2::Zero();  ///< undistorted normalized coordinate
  Vec2 uv = Vec2::Zero();  ///< pixel (informational)
};

/// What processing one image did: everything of EstimatorOutput but the
/// state (Estimator::Output adds it).
struct ImageReport {
  int64_t t_ns = 0;        ///< image stamp (camera clock)
  FeatureCounts features;  ///< slam and clones: filled by Output
  StageTimings timings;
  bool zupt = false;
  std::string message;
};

/// Measures wall and thread-CPU time from construction.
class Stopwatch {
 public:
  Stopwatch();
  double WallMs() const;
  double CpuMs() const;
  /// Stores both into `field` of t->wall_ms and t->cpu_ms.
  void Record(double StageTimes::*field, StageTimings* t) const;

 private:
  std::chrono::steady_clock::time_point wall_;
  double cpu_ms_;
};

class Estimator {
 public:
  /// Validates the options and the calibration and creates the KLT tracker.
  static Result<std::unique_ptr<Estimator>> Create(const EstimatorOptions& options,
                                                   const CameraCalibration& calibration,
                                                   const ImuNoise& noise);
  /// With a caller-provided front end (it must append to its own database);
  /// nullptr: no front end, use AddFeatureObservations.
  static Result<std::unique_ptr<Estimator>> Create(const EstimatorOptions& options,
                                                   const CameraCalibration& calibration,
                                                   const ImuNoise& noise,
                                                   std::unique_ptr<Tracker> tracker);

  /// Buffers one IMU sample. Errors (the sample is not used): non-finite
  /// values, a stamp not after the previous one (names both). A gap above
  /// propagator.max_imu_gap_s is an error too; the filter is then reset (it
  /// re-initializes) and the sample starts the new buffer.
  Status AddImu(const ImuSample& sample);

  /// Processes one image (CV_8UC1 or CV_8UC3 RGB of the calibration's size)
  /// stamped t_ns (camera clock, strictly increasing) and returns the
  /// estimate after it: ProcessImage, then Output. The IMU up to
  /// t_ns + time_offset must have been added (the last sample may be held
  /// for propagator.max_imu_extrapolation_s). Errors for a bad stamp or image
  /// (INVALID_ARGUMENT, naming both stamps / both sizes; the image is checked
  /// by the front end, Tracker::Track) leave the estimator as it was;
  /// OUT_OF_RANGE when the IMU does not reach the image (the image is then
  /// consumed by the front end but not used by the filter). A numerical
  /// failure inside the filter is not an error: the filter resets (the
  /// output says so in `message` and reports kInitializing).
  Result<EstimatorOutput> AddImage(int64_t t_ns, const cv::Mat& image);

  /// AddImage without the output: for callers that apply further updates to
  /// this image's state (the map update of the Localizer) and then compose
  /// the output once with Output(report).
  Result<ImageReport> ProcessImage(int64_t t_ns, const cv::Mat& image);

  /// The estimate now (the state after every update so far) with the
  /// per-image report of the last processed image.
  EstimatorOutput Output(const ImageReport& report) const;

  /// Like AddImage with the measurements of an external front end.
  Result<EstimatorOutput> AddFeatureObservations(int64_t t_ns,
                                                 const std::vector<FeatureMeasurement>& obs);

  /// Starts the filter from a given state at imu time t_imu_ns (e.g. ground
  /// truth); the IMU from t_imu_ns on must be added. P is the 15x15
  /// covariance in the state.h order; without it the initializer's sigmas
  /// are used (InitialStateCovariance, server/sensor/initial_state.h: roll,
  /// pitch and yaw about the world axes).
  Status InitializeFromState(int64_t t_imu_ns, const ImuState& x, const Mat15* P = nullptr);

  /// Turns on the map update (map_update.h) with its options (validated).
  Status EnableMapUpdate(const MapUpdateOptions& options);
  bool map_update_enabled() const { return map_updater_.has_value(); }

  /// The map update of the live image at clone obs.clone_t_ns: the
  /// measurement models of map_update.h on the map worker's matches, the
  /// track association with `tracks_at_clone` (the front end's features in
  /// that image), then the fusion (ApplyMapMeasurements). Errors:
  /// FAILED_PRECONDITION before EnableMapUpdate or initialization, NOT_FOUND
  /// when the clone is not in the window, INVALID_ARGUMENT for a non-finite
  /// rendered pose or a rendered camera without a size.
  Result<MapUpdateReport> ApplyMapObservations(const MapObservations& obs,
                                               const std::vector<ActiveFeature>& tracks_at_clone);

  /// The fusion of modelled map measurements (map_update.h) of the live image
  /// at clone_t_ns: bearings (SLAM, attached to their track, or at once),
  /// then 2D-3D constraints. A numerical failure of one part is reported in
  /// the report's message (that part is not applied). Errors:
  /// FAILED_PRECONDITION before initialization, NOT_FOUND when the clone is
  /// not in the window, INVALID_ARGUMENT for non-finite values or a
  /// covariance that is not positive definite (nothing is applied).
  Result<MapUpdateReport> ApplyMapMeasurements(int64_t clone_t_ns, const MapMeasurements& m);

  /// Mean-only prediction of the IMU pose at imu time t_ns (>= the state
  /// time) from the latest state and the buffered IMU.
  Result<PredictedPose> PredictAt(int64_t t_ns) const;

  /// T_world_cam of a clone in the window (e.g. to render the map there).
  Result<SE3d> CloneCameraPose(int64_t clone_t_ns) const;
  std::vector<int64_t> CloneStamps() const;
  bool HasClone(int64_t clone_t_ns) const { return state_.clones.count(clone_t_ns) > 0; }

  TrackingState tracking_state() const { return tracking_; }
  bool initialized() const { return initialized_; }
  const State& state() const { return state_; }
  const EstimatorOptions& options() const { return options_; }
  const CameraCalibration& calibration() const { return calib_; }
  /// The front end (nullptr without one), e.g. to seed tracks at map matches.
  Tracker* tracker() { return tracker_.get(); }
  std::shared_ptr<FeatureDatabase> database() const { return database_; }

  /// Forgets the filter state and the IMU buffer (the front end keeps going).
  void Reset();

 private:
  Estimator(const EstimatorOptions& options, const CameraCalibration& calib, const ImuNoise& noise,
            std::unique_ptr<Tracker> tracker);

  Status CheckImageStamp(int64_t t_ns) const;
  Result<ImageReport> ProcessFrame(int64_t t_ns, const StageTimings& tracking,
                                   const Stopwatch& t_start,
                                   std::unordered_map<FeatureId, Vec2> uv);
  Status StartFromInitialState(const InitialState& init);
  Status AugmentClone(int64_t t_cam_ns, const Vec3& omega_imu);
  Status MarginalizeOldestClone(SlamStats* slam_stats);
  void PruneImu();
  void FillOutput(int64_t t_ns, EstimatorOutput* out) const;
  /// ApplyMapMeasurements after its checks (valid measurements, a clone in
  /// the window).
  MapUpdateReport FuseMapMeasurements(int64_t clone_t_ns, const MapMeasurements& m);
  /// Median pixel motion of the features also seen in the previous image (-1: none).
  double MedianDisparity(std::unordered_map<FeatureId, Vec2> now);
  void ResetFilter(const std::string& why);

  EstimatorOptions options_;
  CameraCalibration calib_;
  ImuNoise noise_;  ///< with the propagator multipliers applied
  std::unique_ptr<Tracker> tracker_;
  std::shared_ptr<FeatureDatabase> database_;

  State state_;
  bool initialized_ = false;
  bool have_epoch_ = false;
  TrackingState tracking_ = TrackingState::kInitializing;
  std::deque<ImuSample> imu_;
  std::optional<int64_t> last_image_t_ns_;

  StaticInitializer initializer_;
  MsckfUpdater msckf_;
  SlamFeatures slam_;
  ZuptUpdater zupt_;
  std::optional<MapUpdater> map_updater_;  ///< map sessions (EnableMapUpdate)
  Chi2Table chi2_;
  bool moved_ = false;  ///< for zupt.only_at_beginning

  FixedObservationMap pending_fixed_;            ///< views waiting for their track
  std::unordered_map<FeatureId, Vec2> last_uv_;  ///< previous image's pixels (disparity)
};

}  // namespace nerfvins::estimator
