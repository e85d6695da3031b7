// The dataset simulator (nerfvins-sim): a TUM trajectory -> spline -> IMU +
// rendered camera frames + ground truth, written as an EuRoC/ASL folder.
//
// Pipeline of RunSim (each step's output is exactly determined by the
// options, so the same options and seed give byte-identical files):
//   1. read the trajectory (TUM or ASL ground truth) and fit an SE3Spline
//      (tools/sim/se3_spline.h) to it, time axis = seconds since the first
//      pose (rounded to 1 us);
//   2. crop [start, start + duration] (seconds from the trajectory start);
//   3. IMU at imu_rate_hz from the spline's analytic derivatives with Kalibr
//      noise (tools/sim/imu_synth.h); ground truth at every IMU stamp;
//   4. camera frames at cam_rate_hz: the frame stamped t_cam shows the scene at
//      t_imu = t_cam + time_offset (Kalibr timeshift_cam_imu), from
//          T_world_cam = T_world_imu(t_imu) * T_imu_cam,
//      rendered by a renderer plugin ("mesh" loading out_dir/scene) with the
//      Kalibr camera scaled to width x height (Camera::Scaled / Resized);
//      frames whose t_imu is outside the cropped spline range are not made;
//   5. optional image noise N(0, sigma^2) gray levels per pixel and channel.
//
// Output (out_dir):
//   mav0/imu0/data.csv, mav0/imu0/sensor.yaml
//   mav0/cam0/data.csv, mav0/cam0/data/<t_ns>.png, mav0/cam0/sensor.yaml
//   mav0/state_groundtruth_estimate0/data.csv (+ sensor.yaml)
//   kalibr_imucam_chain.yaml   the simulated camera (scaled), T_cam_imu, timeshift
//   kalibr_imu_chain.yaml      the simulated IMU noise and rate
//   scene/                     the mesh scene (tools/sim/ar_table_scene.h)
//   cam0_poses_tum.txt         T_world_cam of every frame (TUM, stamped t_cam)
//   sim_summary.yaml           options, counts and spline fit errors (no wall times)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "tools/sim/ar_table_scene.h"
#include "tools/sim/se3_spline.h"

namespace nerfvins::sim {

/// The folder of the shared project data: $NERFVINS_SHARED_DIR if set, else
/// the first existing of ./../shared, ./shared and <executable>/../../../shared
/// (build/bin -> repository/../shared). Empty if none exists.
std::string FindSharedDir();
/// FindSharedDir()/rel if that file exists, else "".
std::string FindSharedFile(const std::string& rel);

/// Defaults of the calibration files, relative to the shared folder.
inline constexpr const char* kDefaultCamCalibRel =
    "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml";
inline constexpr const char* kDefaultImuCalibRel = "data/calib/ar_table_d455/kalibr_imu_chain.yaml";

struct SimOptions {
  /// Input trajectory of the IMU in the world (TUM "t x y z qx qy qz qw", or
  /// an ASL ground-truth CSV). Required unless scene_only.
  std::string trajectory_path;
  /// Output folder (created). Required. If it already holds mav0/ or scene/,
  /// RunSim fails unless `overwrite`, which first deletes those two folders
  /// (nothing else), so no stale frame survives from an earlier run.
  std::string out_dir;
  bool overwrite = false;
  /// Kalibr camchain(-imucam) YAML; "" = the shared AR-table D455 file.
  std::string cam_calib_path;
  /// Kalibr IMU YAML; "" = the shared AR-table D455 file.
  std::string imu_calib_path;

  /// Crop: seconds from the trajectory start, >= 0.
  double start_s = 0.0;
  /// Seconds to simulate, > 0; <= 0 means to the end of the trajectory.
  double duration_s = 0.0;

  double imu_rate_hz = 400.0;  ///< (0, 10000]
  double cam_rate_hz = 30.0;   ///< (0, 1000]
  int width = 424;             ///< output image width, px, [16, 8192]
  int height = 240;            ///< output image height, px, [16, 8192]

  SceneVariant scene = SceneVariant::kDefault;
  /// Only write out_dir/scene/ (no trajectory needed).
  bool scene_only = false;

  uint64_t seed = 1;                       ///< IMU noise and image noise seed
  bool imu_white_noise = true;             ///< add gyro/accel white noise
  bool imu_bias_walk = true;               ///< random-walk the biases
  Vec3 initial_bias_gyro = Vec3::Zero();   ///< rad/s
  Vec3 initial_bias_accel = Vec3::Zero();  ///< m/s^2
  /// Image noise std in gray levels, [0, 100]; 0 = none.
  double image_noise_sigma = 0.0;
  /// Write 8-bit grey PNGs instead of RGB.
  bool gray = false;
  /// PNG compression level of the frames, [0, 9].
  int png_compression = 1;

  SplineFitOptions spline;

  /// Renderer plugin (short name or path) and extra plugin directories.
  std::string renderer = "mesh";
  std::vector<std::string> plugin_dirs;
  /// Render threads (each owns a renderer instance), [1, 64]. Output does not
  /// depend on it.
  int num_threads = 2;
  /// Progress line on stderr.
  bool progress = true;

  Status Validate() const;
};

struct SimSummary {
  std::string out_dir;
  std::string scene_dir;
  int num_imu = 0;
  int num_frames = 0;
  int64_t t_origin_ns = 0;  ///< time of spline t = 0 (first trajectory pose)
  int64_t t_first_imu_ns = 0;
  int64_t t_last_imu_ns = 0;
  int64_t t_first_frame_ns = 0;  ///< camera stamps (t_cam)
  int64_t t_last_frame_ns = 0;
  SplineFitReport fit;  ///< spline vs the input poses
  Camera camera;        ///< the simulated (scaled) camera
  double seconds_scene = 0.0;
  double seconds_fit = 0.0;
  double seconds_imu = 0.0;
  double seconds_render = 0.0;
  double seconds_total = 0.0;

  /// Multi-line human-readable report.
  std::string BriefReport() const;
};

/// Runs the simulator (see the file comment). Never aborts; errors name the
/// file / option / frame.
Result<SimSummary> RunSim(const SimOptions& options);

/// The stamps of camera frames for a cropped spline: t_cam(k) = begin +
/// round(k * 1e9 / rate) ns (offsets from t_origin), keeping those whose
/// t_cam + time_offset lies inside [begin, end] and the spline range.
std::vector<int64_t> CameraStampOffsets(const SE3Spline& spline, int64_t begin_offset_ns,
                                        int64_t end_offset_ns, double cam_rate_hz,
                                        double time_offset_s);

}  // namespace nerfvins::sim
