// RunEstimator: what `nerfvins-run` does, as a library call. Runs the MSCKF
// estimator (server/estimator/estimator.h) offline over an EuRoC/ASL folder
// and writes the trajectory in TUM format with the 12 ov_eval covariance
// columns (orientation upper triangle, then position upper triangle).
//
// Order of the data: for every cam0 image (stamp t_cam), all IMU samples up
// to and including the first one at or after t_imu = t_cam + time_offset
// (Kalibr timeshift_cam_imu) are added, then the image. Poses are written for
// every image after initialization, stamped in the IMU clock (t_cam +
// time_offset, the clock of the ground truth), with the covariance of the
// estimator's pose (state.h convention).
//
// Initialization: "static" (the estimator's IMU detector) or "gt": the
// last ground-truth state at or before the first image's IMU time (else the
// first one), propagated to the image, with the initializer's prior sigmas
// as covariance.
//
// Deterministic: the same dataset and options give the same output bytes.
#pragma once

#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "server/estimator/estimator.h"
#include "server/util/status.h"

namespace nerfvins::run {

enum class InitMode { kStatic, kGroundTruth };
/// "static" | "gt".
Result<InitMode> ParseInitMode(const std::string& name);
const char* InitModeName(InitMode mode);

struct RunOptions {
  /// ASL folder: the one holding mav0/ (or mav0/ itself). Required.
  std::string dataset_dir;
  /// Kalibr camchain YAML; "" = <dataset_dir>/kalibr_imucam_chain.yaml.
  std::string calib_path;
  /// Kalibr IMU YAML; "" = <dataset_dir>/kalibr_imu_chain.yaml.
  std::string imu_calib_path;
  /// Estimator options YAML (server/estimator/options.h); "" = defaults.
  std::string config_path;
  InitMode init = InitMode::kStatic;
  /// TUM output with covariance columns. Required.
  std::string out_path;
  /// Per-stage timing statistics and counts as JSON ("" = none).
  std::string timing_json_path;
  /// Process only images in [start_s, start_s + duration_s] of the sequence
  /// (seconds from the first image); duration <= 0 = to the end.
  double start_s = 0.0;
  double duration_s = 0.0;
  /// Progress line on `log` every this many images (0 = none).
  int progress_every = 200;
  /// OpenCV worker threads (cv::setNumThreads). 1 (default) keeps all work
  /// of an image on the estimator thread, so the CPU-time figures cover it
  /// and the run does not compete with itself; >= 1.
  int threads = 1;

  Status Validate() const;
};

/// Statistics of one stage's per-image wall time, ms.
struct StageStats {
  double median = 0;
  double p95 = 0;
  double mean = 0;
  double max = 0;
};

struct RunSummary {
  int num_images = 0;        ///< images processed
  int num_imu = 0;           ///< IMU samples added
  int num_poses = 0;         ///< poses written (after initialization)
  int num_lost = 0;          ///< images reported as lost
  int num_zupt = 0;          ///< images with a zero-velocity update
  int num_resets = 0;        ///< filter resets (numerical failures, IMU gaps)
  double t_init_s = -1;      ///< seconds from the first image to initialization
  double seconds_total = 0;  ///< wall time of the whole run
  /// By stage: tracking, propagation, msckf, slam, update (msckf + slam),
  /// marginalization, total. Over the images after initialization. Wall
  /// time, and the estimator thread's CPU time (the compute cost, not
  /// inflated by other processes on shared cores).
  std::map<std::string, StageStats> stages_wall;
  std::map<std::string, StageStats> stages_cpu;
  /// Mean feature counts per image after initialization.
  double mean_tracked = 0, mean_msckf_used = 0, mean_slam = 0;

  /// The timing table (median and p95 per stage) and counts.
  std::string BriefReport() const;
};

/// Runs the estimator. Progress lines go to `log`. Errors name the file, the
/// image or the option that was wrong.
Result<RunSummary> RunEstimator(const RunOptions& options, std::ostream& log);

/// Median / p95 / mean / max of a list (zeros when empty).
StageStats ComputeStageStats(std::vector<double> values);

}  // namespace nerfvins::run
