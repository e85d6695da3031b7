// In-process synthetic visual-inertial data for the estimator's tests and
// benchmarks (no images): an analytic trajectory, IMU samples with Kalibr
// noise and bias random walks, and feature tracks of landmarks seen by a
// pinhole camera with pixel noise.
//
// Trajectory (world z up): a circle of radius `radius_m` at `speed_mps` with
// a vertical wave, and a yaw that follows the circle plus roll/pitch/yaw
// oscillations:
//   p(t) = (r cos(w t), r sin(w t), z0 + a_z sin(2 w t)),   w = speed / r
//   R_world_imu(t) = Rz(w t + pi/2 + 0.3 sin(1.3 t)) Ry(0.2 sin(0.9 t)) Rx(0.15 sin(1.7 t + 1))
// v and a are analytic; the body rate is the central difference
// Log(R(t-h)^T R(t+h)) / 2h with h = 1e-5 s (error ~1e-10 rad/s).
//
// IMU (Kalibr model): gyro = w_imu + b_g + n_g, accel = R^T (a - g) + b_a + n_a,
// n ~ N(0, sigma^2 rate), b_{k+1} = b_k + sigma_w / sqrt(rate) N(0, I).
//
// Features: every image keeps `features_per_frame` landmarks in view. A new
// landmark is placed at a uniformly random pixel and depth in
// [min_depth_m, max_depth_m] of the current (true) camera and lives for a
// random number of images in [min_track_length, max_track_length], or until it
// leaves the image. Each observation is the true projection plus N(0,
// pixel_sigma^2) pixel noise, undistorted to normalized coordinates (pinhole,
// no distortion). Landmark ids are unique and never reused.
//
// Deterministic for a seed (std::mt19937_64, std::normal_distribution).
#pragma once

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "server/estimator/estimator.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

struct SyntheticOptions {
  double duration_s = 20.0;
  double imu_rate_hz = 200.0;
  double camera_rate_hz = 20.0;
  int64_t t_start_ns = 1'000'000'000;
  double radius_m = 2.0;
  double speed_mps = 0.8;
  double height_m = 1.2;
  double vertical_amplitude_m = 0.3;
  ImuNoise noise{1.7e-4, 2.0e-5, 2.0e-3, 3.0e-3, 200.0};  // EuRoC-like
  Vec3 initial_bias_gyro = Vec3(0.002, -0.003, 0.001);
  Vec3 initial_bias_accel = Vec3(0.03, -0.02, 0.05);
  bool imu_noise = true;
  double pixel_sigma = 1.0;
  int width = 424, height = 240;
  double focal_px = 230.0;
  int features_per_frame = 100;
  int min_track_length = 3;
  int max_track_length = 30;
  double min_depth_m = 1.0;
  double max_depth_m = 8.0;
  uint64_t seed = 1;
};

struct SyntheticFrame {
  int64_t t_ns = 0;
  std::vector<FeatureMeasurement> features;
  SE3d T_world_imu;  ///< ground truth at t_ns
};

struct SyntheticDataset {
  SyntheticOptions options;
  CameraCalibration calibration;
  ImuNoise noise;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> imu_truth;  ///< at every IMU stamp
  std::vector<SyntheticFrame> frames;
  std::unordered_map<FeatureId, Vec3> landmarks;  ///< p_world of every id
};

SyntheticDataset Synthesize(const SyntheticOptions& options);

/// Ground truth of the analytic trajectory at time t (s since t_start) with
/// the biases left at zero.
GroundTruthState SyntheticTruth(const SyntheticOptions& options, double t);

/// Result of running the estimator over a synthetic dataset.
struct SyntheticRun {
  std::vector<double> t_s;
  std::vector<double> nees_position;     ///< 3-dof, per image
  std::vector<double> nees_orientation;  ///< 3-dof, per image
  std::vector<double> error_position_m;
  std::vector<double> error_orientation_rad;
  std::vector<EstimatorOutput> outputs;
  double mean_nees_position = 0;
  double mean_nees_orientation = 0;
};

/// Callback after each image: may apply map observations (the estimator, the
/// frame just processed, its index).
using SyntheticFrameHook = std::function<Status(Estimator*, const SyntheticFrame&, size_t)>;

/// Starts the estimator from the ground truth of the first image (perturbed
/// by a draw from `P0` with `init_seed` unless P0 is zero) and feeds the IMU
/// and features in time order.
Result<SyntheticRun> RunOnSynthetic(const SyntheticDataset& data, const EstimatorOptions& options,
                                    const Mat15& P0, uint64_t init_seed,
                                    const SyntheticFrameHook& hook = nullptr);

}  // namespace nerfvins::estimator
