// The initial state of a run taken from the ground truth (`--init gt` of
// nerfvins-run, `nerfvins-client stream` and the load test: evaluation and
// ablations, named as such), and the prior covariance of an initial state.
//
// Covariance convention (server/estimator/state.h): the 15 error-state
// entries are [dtheta 0:3 | dp 3:6 | dv 6:9 | db_g 9:12 | db_a 12:15] with
// R_true = R Exp(dtheta), dtheta in the IMU frame; the others additive, in
// the world frame.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins {

/// 15x15 covariance in the error-state order above.
using InitialStateCovarianceMatrix = Eigen::Matrix<double, 15, 15>;

/// Prior standard deviations of an initial state (the estimator's
/// InitializerOptions sigmas). Roll and pitch ("tilt") and yaw are rotations
/// about the axes of the gravity-aligned world frame.
struct InitialStateSigmas {
  double tilt_rad = 0.005;         ///< roll and pitch; floored at 1e-4 (a zero would be singular)
  double yaw_rad = 1e-3;           ///< about world z
  double position_m = 1e-3;        ///< per world axis
  double velocity_mps = 0.02;      ///< per world axis
  double gyro_bias_radps = 0.005;  ///< per axis
  double accel_bias_mps2 = 0.1;    ///< per axis
};

/// The prior covariance of an initial state with orientation R_world_imu:
/// diagonal, except the orientation block (the "tilt block"), which carries
/// the world-axis sigmas into the IMU-frame error:
///     P_theta = R^T diag(tilt^2, tilt^2, yaw^2) R,     R = R_world_imu,
/// since a world rotation Exp(phi) R equals R Exp(R^T phi).
InitialStateCovarianceMatrix InitialStateCovariance(const Mat3& R_world_imu,
                                                    const InitialStateSigmas& sigmas);

/// The ground-truth state a run starts from: the last sample at or before
/// `t_first_image_imu_ns` (the imu-clock time t_cam + time_offset of the
/// first image the run processes; the estimator propagates from it to the
/// image), else the first sample (earlier images are then skipped by the
/// estimator). `ground_truth` sorted by time. NOT_FOUND when it is empty.
/// The prior covariance to go with it is InitialStateCovariance of its
/// orientation (the estimator's own default when none is given).
Result<GroundTruthState> GroundTruthInitialState(const std::vector<GroundTruthState>& ground_truth,
                                                 int64_t t_first_image_imu_ns);

/// Where a --init gt run starts, and from which state.
struct GroundTruthStart {
  size_t first_image = 0;  ///< index into the images given to GroundTruthStartOf
  GroundTruthState state;  ///< GroundTruthInitialState of that image
};

/// The first image a --init gt run can start from: the first whose
/// GroundTruthInitialState (at its imu-clock time t_cam + time_offset, in
/// `image_t_imu_ns`, sorted) is at or before the image and at or after the
/// first IMU sample `t_first_imu_ns`, so that the IMU propagates the state to
/// the image. The images before it are skipped; each has its imu-clock time
/// before the returned state. (A camera that starts before its IMU, or a
/// time offset that moves a crop's first image before the IMU's first
/// sample, as in the d455 sims.) NOT_FOUND when the ground truth is empty,
/// OUT_OF_RANGE when no image qualifies.
Result<GroundTruthStart> GroundTruthStartOf(const std::vector<GroundTruthState>& ground_truth,
                                            const std::vector<int64_t>& image_t_imu_ns,
                                            int64_t t_first_imu_ns);

}  // namespace nerfvins
