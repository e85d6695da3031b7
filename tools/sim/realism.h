// The realism gap: how a real rig's camera, IMU and calibration differ from
// the ideal ones, as options (presets clean | d455 | phone, every value
// overridable from YAML) and the values drawn from them for one run.
//
// `clean` turns everything off: the simulator then writes exactly what it
// wrote before realism existed. `d455` models the AR-table rig (RealSense
// D455 colour camera, global shutter, BMI055-class IMU); `phone` a handheld
// with a rolling-shutter camera. tools/sim/README.md gives the source of every
// default (datasheet, paper, or "engineering estimate").
//
// YAML (--realism-config FILE) maps 1:1 onto the structs below, on top of the
// preset; unknown keys are errors naming the key path:
//
//   camera:
//     exposure:        {auto, exposure_ms, gain, min_exposure_ms, max_exposure_ms,
//                       min_gain, max_gain, target_mean, ae_rate, ae_latency_frames,
//                       ae_preroll, saturation_exposure_ms}
//     motion_blur:     {enabled, max_step_px, max_samples}
//     rolling_shutter: {readout_ms, min_bands}
//     sensor:          {noise, full_well_e, adc_bits, read_noise_dn, prnu}
//     optics:          {vignetting, white_balance_sigma, srgb, jpeg_quality}
//   imu:               {gyro_bias_sigma, accel_bias_sigma, scale_sigma,
//                       misalignment_sigma_deg, gyro_lsb, accel_lsb,
//                       imu_jitter_us, cam_jitter_us, noise_factor}
//   calibration:       {rotation_deg, translation_m, time_offset_s, focal_rel,
//                       principal_point_px, distortion_rel}
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::sim {

/// Exposure time and analogue gain, and the auto-exposure loop
/// (tools/sim/camera_model.h, AeStep).
struct ExposureOptions {
  /// Auto-exposure on; off = the fixed exposure_ms and gain below.
  bool auto_exposure = true;
  /// Fixed (or, without pre-roll, initial) exposure time in ms and gain.
  double exposure_ms = 8.0;
  double gain = 1.0;
  /// Limits of the AE, ms and x. 0 < min <= max; exposure <= 1000 ms, gain <= 64.
  double min_exposure_ms = 1.0;
  double max_exposure_ms = 20.0;
  double min_gain = 1.0;
  double max_gain = 8.0;
  /// AE target: mean output level (0..1 of 255, luma of the 8-bit image).
  double target_mean = 0.45;
  /// Fraction of the log exposure error the AE corrects per frame, (0, 1].
  double ae_rate = 0.35;
  /// A frame's statistics steer the exposure of the frame this many frames
  /// later (sensor register latency), [1, 8].
  int ae_latency_frames = 2;
  /// Start with the AE converged on the first frame's view (a camera that was
  /// streaming before the recording started). false = start at exposure_ms / gain.
  bool ae_preroll = true;
  /// Sensitivity: the exposure (ms, at gain 1) at which a linear radiance of 1
  /// (a white surface lit at the renderer's full scale) fills the full well.
  double saturation_exposure_ms = 4.5;
};

/// Motion blur: each frame integrates the render along the true trajectory
/// over its exposure window (tools/sim/camera_model.h, PlanExposure).
struct MotionBlurOptions {
  bool enabled = true;
  /// Sub-samples so that no image point moves more than this between two
  /// consecutive sub-sample times (px), (0, 10]. One pixel: the copies of the
  /// image that make up the blur are at most a pixel apart (README.md measures
  /// the difference to 0.25 px steps).
  double max_step_px = 1.0;
  /// Cap on the renders per frame, [1, 512].
  int max_samples = 64;
};

/// Rolling shutter: rows are exposed one after another.
struct RollingShutterOptions {
  /// Time from the first row's exposure to the last row's, ms; 0 = global
  /// shutter. [0, 100].
  double readout_ms = 0.0;
  /// At least this many distinct render times over the readout, [1, 4096].
  int min_bands = 16;
};

/// Photon transfer of the sensor (Poisson-Gaussian noise, EMVA 1288 model).
struct SensorOptions {
  bool noise = true;
  /// Full-well capacity, electrons, [100, 1e6].
  double full_well_e = 9000.0;
  /// ADC resolution, bits, [8, 16]: the raw signal is quantized to 2^bits levels.
  int adc_bits = 10;
  /// Read noise at unit gain, in ADC counts (DN), [0, 100].
  double read_noise_dn = 1.5;
  /// Photo-response non-uniformity: std of the per-pixel gain, [0, 0.1].
  double prnu = 0.005;
};

/// Lens and image processing.
struct OpticsOptions {
  /// Relative illumination loss at the image corners (0.3 = corners get 70 %),
  /// [0, 0.9]; falls off as 1 - vignetting * (r / r_corner)^2.
  double vignetting = 0.3;
  /// Per-run white-balance error: R and B gains ~ N(1, sigma) relative to G, [0, 0.5].
  double white_balance_sigma = 0.03;
  /// sRGB tone response (false: linear output).
  bool srgb = true;
  /// JPEG round trip at this quality (frames stay PNG files holding what a
  /// JPEG stream delivers); 0 = none. [0, 100].
  int jpeg_quality = 90;
};

struct CameraRealismOptions {
  ExposureOptions exposure;
  MotionBlurOptions motion_blur;
  RollingShutterOptions rolling_shutter;
  SensorOptions sensor;
  OpticsOptions optics;
};

/// IMU errors beyond the Kalibr white noise + random walk.
struct ImuRealismOptions {
  /// Turn-on bias std per axis: gyro rad/s, accel m/s^2, [0, 10].
  double gyro_bias_sigma = 0.003;
  double accel_bias_sigma = 0.05;
  /// Scale-factor error std per axis (relative), [0, 0.1].
  double scale_sigma = 0.003;
  /// Axis misalignment: std of each off-diagonal term of the sensor matrix, degrees, [0, 5].
  double misalignment_sigma_deg = 0.1;
  /// Output resolution (LSB); 0 = no quantization. Gyro rad/s, accel m/s^2.
  double gyro_lsb = 0.0017453292519943296;  // 0.1 deg/s
  double accel_lsb = 0.00980665;            // 1 mg
  /// Time-stamp jitter std, microseconds, [0, 10000].
  double imu_jitter_us = 20.0;
  double cam_jitter_us = 100.0;
  /// The simulated white noise and random walk are this factor times the
  /// Kalibr figures of the user's file, [1, 100].
  double noise_factor = 1.3;
};

/// How far the calibration the user has (DIR/kalibr_*.yaml) is from the
/// truth (DIR/truth/). Each is the RMS size of a zero-mean Gaussian error.
struct CalibrationErrorOptions {
  double rotation_deg = 0.3;        ///< |rotation error| of T_cam_imu, RMS, degrees, [0, 10]
  double translation_m = 0.003;     ///< |translation error| of T_cam_imu, RMS, metres, [0, 0.5]
  double time_offset_s = 0.002;     ///< timeshift_cam_imu error std, seconds, [0, 0.1]
  double focal_rel = 0.003;         ///< fx, fy relative error std, [0, 0.2]
  double principal_point_px = 0.5;  ///< cx, cy error std at the output resolution, px, [0, 20]
  double distortion_rel = 0.05;     ///< relative error std of each distortion coefficient, [0, 1]
};

struct RealismOptions {
  /// "clean" (nothing), "d455" or "phone"; informational once loaded.
  std::string preset = "clean";
  /// false for clean: the simulator's old output, bit for bit.
  bool enabled = false;
  CameraRealismOptions camera;
  ImuRealismOptions imu;
  CalibrationErrorOptions calibration;

  /// Names the key path and the rule broken ("camera.exposure.max_gain must be ...").
  Status Validate() const;
};

/// The options of a preset: "clean" | "d455" | "phone".
Result<RealismOptions> RealismPreset(const std::string& name);

/// Applies the keys of a YAML file on top of *options (all-or-nothing;
/// validated). Errors name the file and the key path.
Status ApplyRealismYamlFile(const std::string& path, RealismOptions* options);
Status ApplyRealismYaml(const std::string& yaml, const std::string& origin,
                        RealismOptions* options);

/// The values drawn for one run (same options + seed => same values).
struct RealismDraw {
  uint64_t seed = 0;
  // IMU: measured = M (true) + bias + noise, M = I + diag(scale) + misalignment.
  Vec3 gyro_bias = Vec3::Zero();   ///< rad/s (turn-on, then random-walks)
  Vec3 accel_bias = Vec3::Zero();  ///< m/s^2
  Vec3 gyro_scale = Vec3::Zero();  ///< relative
  Vec3 accel_scale = Vec3::Zero();
  Mat3 gyro_misalignment = Mat3::Zero();  ///< off-diagonal terms, rad (diagonal 0)
  Mat3 accel_misalignment = Mat3::Zero();
  // Calibration errors: the user's T_cam_imu = Exp(rotation) T_cam_imu_true
  // with its translation + translation; timeshift + time_offset; fx, fy
  // times (1 + focal); cx, cy + principal_point; each distortion coefficient
  // times (1 + distortion[i]).
  Vec3 calib_rotation = Vec3::Zero();  ///< rad (axis-angle)
  Vec3 calib_translation = Vec3::Zero();
  double calib_time_offset_s = 0.0;
  Vec2 calib_focal = Vec2::Zero();
  Vec2 calib_principal_point = Vec2::Zero();
  Vec4 calib_distortion = Vec4::Zero();
  // Camera.
  Vec3 white_balance = Vec3::Ones();  ///< R, G (= 1), B gains of the ISP's error
  uint64_t prnu_seed = 0;
  uint64_t frame_noise_seed = 0;  ///< per-frame streams derive from it
  uint64_t imu_jitter_seed = 0;
  uint64_t cam_jitter_seed = 0;

  Mat3 GyroMatrix() const;   ///< I + diag(gyro_scale) + gyro_misalignment
  Mat3 AccelMatrix() const;  ///< I + diag(accel_scale) + accel_misalignment
};

/// Draws every value (zeros for options of size 0). Deterministic.
RealismDraw DrawRealism(const RealismOptions& options, uint64_t seed);

/// The calibration the user has: `truth` perturbed by the draw (see RealismDraw).
CameraCalibration PerturbCalibration(const CameraCalibration& truth, const RealismDraw& draw);

/// Rounds every gyro / accel component to a multiple of its LSB (0 = no-op).
void QuantizeImu(double gyro_lsb, double accel_lsb, std::vector<ImuSample>* imu);

/// stamps + N(0, sigma_s^2) each (rounded to ns), kept strictly increasing
/// (a stamp that would not be is put 1 us after its predecessor).
std::vector<int64_t> JitterStamps(const std::vector<int64_t>& stamps, double sigma_s,
                                  uint64_t seed);

/// YAML of the options and every drawn value (DIR/truth/realism.yaml).
std::string RealismYaml(const RealismOptions& options, const RealismDraw& draw);

}  // namespace nerfvins::sim
