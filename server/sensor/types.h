// Sensor data types shared by the dataset I/O, the simulator, the estimator
// and the service. Time is int64 nanoseconds; IMU quantities are in the IMU
// frame, SI units. ImuSample, ImuNoise and CameraCalibration are the SDK's
// (nerfvins/sdk/sensor_types.h), so the installed client library uses the
// same definitions.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/sensor_types.h"

namespace nerfvins {

/// Ground-truth state in EuRoC state_groundtruth_estimate0 order.
struct GroundTruthState {
  int64_t t_ns = 0;
  SE3d T_world_imu;
  Vec3 v_world_imu = Vec3::Zero();  ///< velocity of imu in world, m/s
  Vec3 bias_gyro = Vec3::Zero();    ///< rad/s
  Vec3 bias_accel = Vec3::Zero();   ///< m/s^2
};

/// The ground-truth IMU pose at t_ns, interpolated between the bracketing
/// states (slerp + lerp, geometry Interpolate); nullopt outside the
/// ground truth's time range. `gt` sorted by time.
inline std::optional<SE3d> GroundTruthPoseAt(const std::vector<GroundTruthState>& gt,
                                             int64_t t_ns) {
  if (gt.empty() || t_ns < gt.front().t_ns || t_ns > gt.back().t_ns) return std::nullopt;
  auto it = std::lower_bound(gt.begin(), gt.end(), t_ns,
                             [](const GroundTruthState& g, int64_t t) { return g.t_ns < t; });
  if (it->t_ns == t_ns || it == gt.begin()) return it->T_world_imu;
  const GroundTruthState& a = *(it - 1);
  const double u = static_cast<double>(t_ns - a.t_ns) / static_cast<double>(it->t_ns - a.t_ns);
  return Interpolate(a.T_world_imu, it->T_world_imu, u);
}

/// A camera frame record: the stamp and the image file (absolute path).
struct ImageRecord {
  int64_t t_ns = 0;
  std::string path;
};

/// One pose of a TUM trajectory with the optional ov_eval covariance columns.
struct StampedPose {
  double t_s = 0.0;  ///< seconds
  SE3d T_world_body;
  /// 3x3 orientation and position covariances (ov_eval order on disk: the
  /// orientation upper triangle, then the position upper triangle).
  std::optional<Mat3> cov_rotation;
  std::optional<Mat3> cov_position;
};

inline double NsToSec(int64_t t_ns) { return static_cast<double>(t_ns) * 1e-9; }
inline int64_t SecToNs(double t_s) { return static_cast<int64_t>(std::llround(t_s * 1e9)); }

}  // namespace nerfvins
