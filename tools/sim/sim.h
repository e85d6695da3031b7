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
// Realism (SimOptions::realism, tools/sim/realism.h; preset "clean" = none,
// which is the output above bit for bit): with "d455" / "phone"
//   * the calibration the user has (DIR/kalibr_*.yaml, the sensor.yaml files)
//     is the truth perturbed by drawn errors; the truth and every drawn value
//     go to DIR/truth/;
//   * the IMU has turn-on biases, scale-factor and misalignment errors, LSB
//     quantization, time-stamp jitter, and 1.3x the noise of the user's file;
//   * each frame is exposed by the auto-exposure loop, integrated along the
//     true trajectory over its exposure window (motion blur; rolling shutter
//     row by row), developed by the sensor model (Poisson-Gaussian noise,
//     PRNU, vignetting, white balance, sRGB, JPEG) (tools/sim/camera_model.h).
//   The frame stamped t_cam (jittered) has its centre row mid-exposure at
//   t_imu = t_cam,nominal + timeshift_true; cam0_poses_tum.txt holds the
//   camera pose at that instant. Ground truth stays the true trajectory at
//   the true IMU times, with the true biases.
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
//   truth/                     realism only: kalibr_imucam_chain.yaml and
//                              kalibr_imu_chain.yaml (true values), realism.yaml
//                              (options + drawn values), frames.csv (exposure
//                              window, gain and readout of every frame)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "tools/sim/ar_table_scene.h"
#include "tools/sim/realism.h"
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
  /// The scene's lighting (flat = the per-triangle shading of the clean sim).
  SceneLighting lighting = SceneLighting::kFlat;
  /// Only write out_dir/scene/ (no trajectory needed).
  bool scene_only = false;

  /// Camera / IMU / calibration realism; RealismPreset("clean") = none.
  RealismOptions realism;
  /// Informational: the --realism-config file the realism came from ("" = none).
  std::string realism_config_path;

  uint64_t seed = 1;                       ///< IMU noise and image noise seed
  bool imu_white_noise = true;             ///< add gyro/accel white noise
  bool imu_bias_walk = true;               ///< random-walk the biases
  Vec3 initial_bias_gyro = Vec3::Zero();   ///< rad/s
  Vec3 initial_bias_accel = Vec3::Zero();  ///< m/s^2
  /// Image noise std in gray levels, [0, 100]; 0 = none. Clean realism only
  /// (the realistic camera has its own sensor noise).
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
  /// Realism: renders made (sub-samples of all frames), and the range of the
  /// exposure times / gains the frames got.
  int64_t num_renders = 0;
  double min_exposure_s = 0.0, max_exposure_s = 0.0;
  double min_gain = 0.0, max_gain = 0.0;

  /// Multi-line human-readable report.
  std::string BriefReport() const;
};

/// The inputs of a run: the calibration files (defaults from the shared
/// folder) with the camera scaled to the output size, and the spline fitted to
/// the trajectory (time axis: seconds since its first pose, t_origin_ns).
struct SimInputs {
  std::string cam_path;
  std::string imu_path;
  CameraCalibration calib;  ///< camera scaled to options.width x height
  ImuNoise imu_noise;       ///< as the Kalibr file states
  int64_t t_origin_ns = 0;
  SE3Spline spline;
  SplineFitReport fit;
  double seconds_fit = 0.0;
};
Result<SimInputs> LoadSimInputs(const SimOptions& options);

/// Runs the simulator (see the file comment). Never aborts; errors name the
/// file / option / frame.
Result<SimSummary> RunSim(const SimOptions& options);

/// Renders the camera pose at `t_s` (seconds from the trajectory start) as the
/// clean camera (flat lighting) and as the `d455` camera under day, evening
/// and lamp lighting (auto-exposure converged on that view, motion blur of the
/// true motion), 2 x 2 side by side with labels, into the PNG `png_path`.
/// Uses the trajectory, calibration, renderer and seed of `options`; scenes
/// are written to a temporary folder that is removed afterwards.
Status RenderComparison(const SimOptions& options, double t_s, const std::string& png_path);

/// The stamps of camera frames for a cropped spline: t_cam(k) = begin +
/// round(k * 1e9 / rate) ns (offsets from t_origin), keeping those whose
/// t_cam + time_offset lies inside [begin, end] and the spline range.
std::vector<int64_t> CameraStampOffsets(const SE3Spline& spline, int64_t begin_offset_ns,
                                        int64_t end_offset_ns, double cam_rate_hz,
                                        double time_offset_s);

}  // namespace nerfvins::sim
