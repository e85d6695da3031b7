#include "server/sensor/initial_state.h"

#include <algorithm>

namespace nerfvins {

InitialStateCovarianceMatrix InitialStateCovariance(const Mat3& R_world_imu,
                                                    const InitialStateSigmas& s) {
  using Vec15 = Eigen::Matrix<double, 15, 1>;
  const double tilt = std::max(s.tilt_rad, 1e-4);
  Vec15 d;
  d << tilt, tilt, s.yaw_rad, Vec3::Constant(s.position_m), Vec3::Constant(s.velocity_mps),
      Vec3::Constant(s.gyro_bias_radps), Vec3::Constant(s.accel_bias_mps2);
  InitialStateCovarianceMatrix P = d.cwiseProduct(d).asDiagonal();
  const Mat3 Rt = R_world_imu.transpose();
  P.topLeftCorner<3, 3>() = Rt * P.topLeftCorner<3, 3>() * Rt.transpose();
  return P;
}

Result<GroundTruthState> GroundTruthInitialState(const std::vector<GroundTruthState>& gt,
                                                 int64_t t_first_image_imu_ns) {
  if (gt.empty()) return NotFoundError("no ground-truth states to start from");
  auto it = std::upper_bound(gt.begin(), gt.end(), t_first_image_imu_ns,
                             [](int64_t t, const GroundTruthState& g) { return t < g.t_ns; });
  if (it != gt.begin()) --it;
  return *it;
}

Result<GroundTruthStart> GroundTruthStartOf(const std::vector<GroundTruthState>& gt,
                                            const std::vector<int64_t>& image_t_imu_ns,
                                            int64_t t_first_imu_ns) {
  if (gt.empty()) return NotFoundError("no ground-truth states to start from");
  for (size_t k = 0; k < image_t_imu_ns.size(); ++k) {
    const int64_t t = image_t_imu_ns[k];
    NV_ASSIGN_OR_RETURN(GroundTruthState g, GroundTruthInitialState(gt, t));
    if (g.t_ns <= t && g.t_ns >= t_first_imu_ns) return GroundTruthStart{k, g};
    if (t > gt.back().t_ns) break;  // later images only pick the same last state
  }
  return OutOfRangeError(
      "no image has a ground-truth state at or before it and within the IMU's time range (first "
      "IMU sample at " +
      std::to_string(t_first_imu_ns) + " ns, ground truth " + std::to_string(gt.front().t_ns) +
      ".." + std::to_string(gt.back().t_ns) + " ns)");
}

}  // namespace nerfvins
