// Options of the estimator: one struct per module, each with documented
// defaults and Validate() naming the key path, and the YAML loader.
//
// YAML layout (every section and key optional; keys map 1:1 onto the fields,
// unknown keys are errors naming their path):
//
//   tracker_rotation_prior: bool
//   state:        { max_clones, fej, calibrate_extrinsics, calibrate_time_offset,
//                   sigma_extrinsic_rotation_rad, sigma_extrinsic_translation_m,
//                   sigma_time_offset_s, min_tracked_features }
//   propagator:   { max_imu_gap_s, max_imu_extrapolation_s, gravity,
//                   gyro_noise_multiplier, accel_noise_multiplier,
//                   gyro_walk_multiplier, accel_walk_multiplier }
//   tracker:      KltTrackerOptions (server/estimator/frontend/klt_tracker.h)
//   msckf:        { pixel_sigma, chi2_multiplier, min_track_length,
//                   triangulation: { min_depth, max_depth, max_condition,
//                   min_parallax_deg, max_iterations, max_rms_sigma } }
//   slam:         { max_features, pixel_sigma, pixel_drift_sigma, chi2_multiplier }
//   initializer:  InitializerOptions (initializer.h)
//   zupt:         ZuptOptions (zupt.h)
//
// Presets: config/estimator/ar_table.yaml (D455 simulation, 424x240 @ 30 Hz)
// and config/estimator/euroc.yaml (EuRoC VI sensor, 752x480 @ 20 Hz).
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"
#include "server/estimator/frontend/klt_tracker.h"
#include "server/estimator/initializer.h"
#include "server/estimator/msckf_update.h"
#include "server/estimator/slam_features.h"
#include "server/estimator/zupt.h"

namespace nerfvins::estimator {

struct StateOptions {
  /// Clones kept in the sliding window (the MSCKF's maximum track length).
  /// [3, 60].
  int max_clones = 11;
  /// First-estimate Jacobians for the propagation (Phi at the first
  /// estimates; propagator.h).
  bool fej = true;
  /// Where measurement Jacobians are evaluated (feature_update.h
  /// JacobianMode): "observability_constrained" (current estimates, made
  /// orthogonal to the first-estimate unobservable directions),
  /// "first_estimates" (FEJ) or "current".
  std::string measurement_jacobians = "observability_constrained";
  /// Estimate T_imu_cam online (6 state entries) with the given prior sigmas.
  bool calibrate_extrinsics = false;
  /// Estimate the camera-IMU time offset online (1 state entry).
  bool calibrate_time_offset = false;
  double sigma_extrinsic_rotation_rad = 0.005;   ///< (0, 10]
  double sigma_extrinsic_translation_m = 0.005;  ///< (0, 10]
  double sigma_time_offset_s = 0.005;            ///< (0, 1]
  /// Below this many tracked features in an image the tracking state is
  /// reported as lost (the filter keeps propagating). [0, 10000].
  int min_tracked_features = 10;

  Status Validate(const std::string& prefix = "state") const;
};

struct PropagatorOptions {
  /// A larger gap between two IMU samples is an error (the filter resets). (0, 60].
  double max_imu_gap_s = 1.0;
  /// How far the last IMU measurement may be held past the newest sample to
  /// reach an image time, s. [0, 1].
  double max_imu_extrapolation_s = 0.01;
  /// Magnitude of gravity, m/s^2. (0, 100].
  double gravity = 9.81;
  /// Multipliers on the calibration's noise densities / random walks (to
  /// account for unmodelled effects). (0, 10000].
  double gyro_noise_multiplier = 1.0;
  double accel_noise_multiplier = 1.0;
  double gyro_walk_multiplier = 1.0;
  double accel_walk_multiplier = 1.0;

  Status Validate(const std::string& prefix = "propagator") const;
};

struct EstimatorOptions {
  /// Give the front end the gyro-integrated rotation between images as the
  /// tracking prior (Tracker::SetPredictedRotation).
  bool tracker_rotation_prior = true;
  StateOptions state;
  PropagatorOptions propagator;
  KltTrackerOptions tracker;
  MsckfOptions msckf;
  SlamOptions slam;
  InitializerOptions initializer;
  ZuptOptions zupt;

  Status Validate() const;
};

/// Parses YAML text (errors name `origin`, e.g. a file name, and the key path).
Result<EstimatorOptions> LoadEstimatorOptionsFromString(const std::string& yaml,
                                                        const std::string& origin = "<string>");
/// Reads and validates a YAML file.
Result<EstimatorOptions> LoadEstimatorOptions(const std::string& path);

/// The options as YAML (every key; LoadEstimatorOptionsFromString reads it back).
std::string EstimatorOptionsToYaml(const EstimatorOptions& options);

}  // namespace nerfvins::estimator
