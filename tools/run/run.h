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
// Initialization: "static" (the estimator's IMU detector) or "gt":
// GroundTruthInitialState (server/sensor/initial_state.h: the last
// ground-truth state at or before the first image's IMU time, else the first
// one), propagated to the image, with the initializer's prior sigmas as
// covariance (InitialStateCovariance, roll/pitch/yaw about the world axes).
//
// The session is opened by server/session/session_opener.h (OpenSession),
// as the server opens its sessions; the map folder's map.yaml is read in one
// place (MapSourceOfFolder in run.cc).
//
// Deterministic: the same dataset and options give the same output bytes.
#pragma once

#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/estimator/localizer.h"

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
  /// Estimator preset YAML (server/estimator/options.h keys, plus an
  /// optional `map:` section, MapPipelineOptions of
  /// server/estimator/localizer.h); "" = defaults.
  std::string config_path;
  /// Prior map folder (docs/MAP_FORMAT.md). Non-empty turns on the NeRF-VINS
  /// map update (server/estimator/map_update.h, map/map_worker.h).
  std::string map_dir;
  /// The plugins follow the one rule of server/session/session_opener.h
  /// (ChooseMapPlugins). Renderer plugin (name or .so path); "" = the map's
  /// (map.yaml renderer.name).
  std::string renderer;
  /// Renderer configuration YAML file handed to the chosen renderer ("" = none).
  std::string renderer_config_path;
  /// Descriptor plugin; "" = the preset's map.descriptor (default orb; a map
  /// folder names none). The preset's map.descriptor_config applies only when
  /// this is the preset's descriptor.
  std::string descriptor;
  /// Extra plugin directories, searched before $NERFVINS_PLUGIN_PATH and
  /// <bin>/../lib/nerfvins/plugins.
  std::vector<std::string> plugin_dirs;
  /// T_map_world of the session: "auto" (identity with --init gt; an error
  /// otherwise, since that would need ground truth), "identity" (the run's world is the map's
  /// frame, as for a sequence simulated in the mapping run's world with --init gt), "gt-first"
  /// (from the first ground-truth pose and the estimate at the same time: T_map_world =
  /// T_gt_imu(t0) * T_est_imu(t0)^-1), or explicit "x y z qx qy qz qw [s]" or a file holding that
  /// line (ReadSim3dArgument).
  std::string map_alignment = "auto";
  /// Overrides map.synchronous of the preset when set (tests, exact replays).
  int map_synchronous = -1;  ///< -1 keep, 0 false, 1 true
  /// --init gt perturbations (robustness tests): added to the ground-truth
  /// position; the biases start at zero instead of the ground truth's;
  /// a position prior sigma (0 = the initializer's default).
  Vec3 init_position_offset_m = Vec3::Zero();
  bool init_zero_bias = false;
  double init_position_sigma_m = 0.0;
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

  /// Map updates (with --map): per job (wall, on the worker or inline):
  /// render, upsample, describe (both images), match (+ geometric check),
  /// job; and map_update, the filter time on the estimator thread. Also
  /// "vio_thread": the estimator thread's wall time per image including the
  /// map updates it applied (the figure to compare against VIO-only "total").
  bool map_enabled = false;
  std::string renderer_name, descriptor_name;
  std::map<std::string, StageStats> map_stages;
  int64_t map_submitted = 0, map_dropped = 0, map_completed = 0, map_failed = 0, map_skipped = 0,
          map_stale = 0, map_applied = 0;
  double mean_matches_per_update = 0;  ///< over applied jobs
  double mean_inliers_per_update = 0;
  double map_rate_hz = 0;  ///< applied map updates per second of sequence time

  /// The timing table (median and p95 per stage) and counts.
  std::string BriefReport() const;
};

/// Runs the estimator. Progress lines go to `log`. Errors name the file, the
/// image or the option that was wrong.
Result<RunSummary> RunEstimator(const RunOptions& options, std::ostream& log);

/// "identity", "x y z qx qy qz qw [s]" or a file holding that line -> T_map_world (the
/// --map-alignment value, ReadSim3dArgument).
Result<Sim3d> ParseMapAlignment(const std::string& text);

/// Median / p95 / mean / max of a list (zeros when empty).
StageStats ComputeStageStats(std::vector<double> values);

}  // namespace nerfvins::run
