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

}  // namespace nerfvins
