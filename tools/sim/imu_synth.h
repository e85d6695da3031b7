// IMU synthesis from a trajectory spline.
//
// Measurement model (the usual one of MSCKF / OpenVINS, Kalibr conventions),
// at sample k with time t_k:
//     gyro_k  = M_g omega_body(t_k) + b_g,k + n_g,k
//     accel_k = M_a R_world_imu(t_k)^T (a_world(t_k) - g) + b_a,k + n_a,k
// (M_g = M_a = I unless use_sensor_matrices: scale-factor and axis
// misalignment errors, tools/sim/realism.h)
// with g = (0, 0, -9.81) m/s^2, omega/a the exact analytic derivatives of the
// spline. Discrete-time noise from the continuous-time Kalibr densities at the
// sample rate r = 1/dt (the Kalibr/IMU noise model, "IMU Noise Model" wiki):
//     n_k   ~ N(0, sigma_c^2 * r)                 (white noise, sigma_d = sigma_c sqrt(r))
//     b_k+1 = b_k + sigma_w * sqrt(dt) * N(0, I)  (bias random walk)
// The bias used in sample k is b_k, and b_k is what the ground truth records.
//
// Determinism: one std::mt19937_64 stream seeded with `seed`, Box-Muller
// Gaussians (tools/sim/random.h), drawn in a fixed order per sample: gyro
// noise xyz, accel noise xyz, gyro walk xyz, accel walk xyz.
#pragma once

#include <cstdint>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"
#include "tools/sim/se3_spline.h"

namespace nerfvins::sim {

struct ImuSynthOptions {
  /// Sample rate in Hz, (0, 10000]. Stamps are t_begin + round(k * 1e9 / rate) ns.
  double rate_hz = 400.0;
  /// Continuous-time noise densities and random walks (ImuNoise::rate_hz is
  /// ignored: the discrete conversion uses rate_hz above).
  ImuNoise noise;
  bool add_white_noise = true;             ///< add n_g, n_a
  bool add_bias_walk = true;               ///< let the biases random-walk
  Vec3 initial_bias_gyro = Vec3::Zero();   ///< b_g,0, rad/s
  Vec3 initial_bias_accel = Vec3::Zero();  ///< b_a,0, m/s^2
  uint64_t seed = 1;
  /// Apply gyro_matrix / accel_matrix (M_g, M_a) to the true signals.
  bool use_sensor_matrices = false;
  Mat3 gyro_matrix = Mat3::Identity();
  Mat3 accel_matrix = Mat3::Identity();

  Status Validate() const;
};

struct ImuSynthOutput {
  std::vector<ImuSample> imu;                 ///< measurements
  std::vector<GroundTruthState> groundtruth;  ///< true state at each IMU stamp
};

/// Synthesizes IMU samples at stamps
///     t_ns(k) = t_origin_ns + begin_offset_ns + llround(k * 1e9 / rate_hz)
/// for every k whose spline time (t_ns - t_origin_ns) * 1e-9 lies inside
/// [begin, end] and the spline range. The spline's time axis is seconds since
/// t_origin_ns. Returns OUT_OF_RANGE if no sample falls inside.
Result<ImuSynthOutput> SynthesizeImu(const SE3Spline& spline, int64_t t_origin_ns,
                                     int64_t begin_offset_ns, int64_t end_offset_ns,
                                     const ImuSynthOptions& options);

}  // namespace nerfvins::sim
