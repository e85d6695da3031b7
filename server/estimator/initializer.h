// Static initialization from the IMU.
//
// Detection (windows of `window_s` seconds of IMU data ending at the newest
// sample t):
//   * require_jerk = true: the older window [t - 2w, t - w] is still (accel
//     standard deviation, sqrt(mean |a_i - mean(a)|^2), below still_accel_std)
//     and the newest window [t - w, t] is not (above jerk_accel_std): the
//     device was put down, then picked up. The state starts at t - w, the end
//     of the still window, with zero velocity, and is then propagated.
//   * require_jerk = false: the newest window is still; the state starts at t.
//     (For data that is static throughout, e.g. the start of EuRoC V1_01.)
//   The gyro standard deviation must also be below still_gyro_std.
//
// State from the still window (means a^, w^ of the accel and gyro):
//   * gravity: while still a_m = R_world_imu^T (0, 0, g) + b_a + n, so the
//     world z axis in the imu frame is u = a^ / |a^|; R_world_imu is the
//     rotation whose third row is u^T and whose x axis is the imu x axis
//     projected on the horizontal plane (yaw = 0, the gauge choice);
//   * gyro bias b_g = w^ (rate is zero while still);
//   * accel bias b_a = 0: with the device still, a bias component orthogonal
//     to gravity is indistinguishable from a tilt (both shift a^), so it is
//     absorbed by roll/pitch, and its component along gravity only changes
//     |a^|. It becomes observable once the device rotates.
//   * position 0, velocity 0.
// Covariance, consistent with that ambiguity: with the accel bias prior
// db_a ~ N(0, sigma_ba^2 I), the tilt error that absorbs it is
//   dtheta = [u]x db_a / |a^|^2 (+ yaw about u, sigma_yaw),
// so P_tt = A S_ba A^T + sigma_yaw^2 u u^T + sigma_tilt^2 (I - u u^T),
// P_t,ba = A S_ba with A = [u]x / |a^|^2, plus the diagonal priors on
// position, velocity and gyro bias (sigma_bg at least the standard error of
// the window mean, gyro_noise_density / sqrt(w)).
#pragma once

#include <deque>
#include <optional>
#include <string>

#include "nerfvins/sdk/status.h"
#include "server/estimator/state.h"
#include "server/sensor/initial_state.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

struct InitializerOptions {
  /// Length of each detection window, s. (0, 10] (the IMU buffered for it).
  double window_s = 1.0;
  /// Accel standard deviation below which a window is still, m/s^2. (0, 100].
  double still_accel_std = 0.15;
  /// Gyro standard deviation below which a window is still, rad/s. (0, 100]. The sigmas below are
  /// <= 1000.
  double still_gyro_std = 0.05;
  /// Wait for a jerk after the still period (see the file comment).
  bool require_jerk = true;
  /// Accel standard deviation of the newest window that counts as a jerk. > still_accel_std.
  double jerk_accel_std = 0.5;
  /// Prior standard deviations of the initial state.
  double sigma_tilt_rad = 0.005;     ///< roll/pitch beyond the bias ambiguity, >= 0
  double sigma_yaw_rad = 1e-3;       ///< yaw (gauge), > 0
  double sigma_position_m = 1e-3;    ///< position (gauge), > 0
  double sigma_velocity_mps = 0.02;  ///< > 0
  double sigma_gyro_bias = 0.005;    ///< rad/s, > 0
  double sigma_accel_bias = 0.1;     ///< m/s^2, > 0

  Status Validate(const std::string& prefix = "initializer") const;
};

/// The prior sigmas above as the InitialStateCovariance input
/// (server/sensor/initial_state.h): the covariance of a given initial state
/// (Estimator::InitializeFromState without one).
InitialStateSigmas InitialSigmasOf(const InitializerOptions& options);

struct InitialState {
  int64_t t_ns = 0;  ///< imu clock
  ImuState x;
  Mat15 P = Mat15::Identity();
};

class StaticInitializer {
 public:
  /// Only the direction of the mean specific force is used (the tilt), so
  /// no gravity magnitude is needed.
  StaticInitializer(const InitializerOptions& options, const ImuNoise& noise)
      : options_(options), noise_(noise) {}

  /// Tries to initialize from the buffered IMU (sorted). Returns nullopt and a
  /// reason in `why` (if given) while the conditions are not met.
  std::optional<InitialState> TryInitialize(const std::deque<ImuSample>& imu,
                                            std::string* why = nullptr) const;

  /// The state of a still window [t0, t1] (exposed for tests); nullopt if the
  /// window holds fewer than 10 samples.
  std::optional<InitialState> FromStillWindow(const std::deque<ImuSample>& imu, int64_t t0_ns,
                                              int64_t t1_ns) const;

 private:
  InitializerOptions options_;
  ImuNoise noise_;
};

/// The rotation R_world_imu with yaw 0 whose world z axis is `accel_mean`
/// (direction of the specific force while still) in the imu frame.
Mat3 GravityAlignedRotation(const Vec3& accel_mean);

}  // namespace nerfvins::estimator
