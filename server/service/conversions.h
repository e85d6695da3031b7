// Conversions between the nerfvins.v1 protobuf messages and the library types
// (server/sensor/types.h, nerfvins/sdk/lie.h), shared by the server and the
// client library. Every From* conversion validates its input: non-finite
// values, non-unit quaternions, bad sizes are INVALID_ARGUMENT naming the
// field path (e.g. "open.calibration.camera.fx must be finite and > 0, got nan").
//
// Conventions are the proto header's: T_a_b poses, Hamilton quaternions with
// named x, y, z, w fields, int64 ns stamps, 6x6 row-major covariances ordered
// [orientation, position].
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "nerfvins/v1/localization.pb.h"
#include "server/sensor/types.h"

namespace nerfvins::service {

namespace pb = ::nerfvins::v1;

// ---- library -> proto -------------------------------------------------------
void ToProto(const Vec3& v, pb::Vector3* out);
void ToProto(const Quat& q, pb::Quaternion* out);
void ToProto(const SE3d& T, pb::Pose* out);
void ToProto(const Sim3d& T, pb::Sim3* out);
void ToProto(const CameraCalibration& calib, pb::CameraCalibration* out);
void ToProto(const ImuNoise& noise, pb::ImuNoise* out);
void ToProto(const ImuSample& s, pb::ImuSample* out);
/// Row-major 36 values.
void CovarianceToProto(const Mat6& P, google::protobuf::RepeatedField<double>* out);

// ---- proto -> library (validated) -------------------------------------------
// Values a client sends are checked against physical limits as well as for
// finiteness (issue 17, finding 10: fx = 1e-300 or an IMU value of 1e300 is
// no sensor's output):
/// Camera: fx, fy in [1, 1e6] px; cx in [-width, 2 width], cy likewise;
/// |distortion| <= 1e3; |T_imu_cam position| <= 100 m.
constexpr double kMinFocalPx = 1.0;
constexpr double kMaxFocalPx = 1e6;
constexpr double kMaxAbsDistortion = 1e3;
constexpr double kMaxImuCamDistanceM = 100.0;
/// IMU samples: |gyro| per axis <= 100 rad/s (5730 deg/s), |accel| per axis
/// <= 1000 m/s^2 (about 100 g).
constexpr double kMaxAbsGyroRadPerS = 100.0;
constexpr double kMaxAbsAccelMPerS2 = 1000.0;
/// IMU noise: densities and walks <= 10 (SI units), rate <= 100 kHz.
constexpr double kMaxImuNoise = 10.0;
constexpr double kMaxImuRateHz = 1e5;
/// Initial states and T_map_world: |position| <= 1e7 m, |velocity| <= 1e4
/// m/s, |gyro bias| <= 10 rad/s, |accel bias| <= 100 m/s^2, sigmas <= 1e6;
/// Sim(3) scale in [1e-6, 1e6].
constexpr double kMaxAbsPositionM = 1e7;
constexpr double kMaxAbsVelocityMPerS = 1e4;
constexpr double kMaxAbsGyroBias = 10.0;
constexpr double kMaxAbsAccelBias = 100.0;
constexpr double kMaxSigma = 1e6;
constexpr double kMinSim3Scale = 1e-6;
constexpr double kMaxSim3Scale = 1e6;

/// `path` names the field in messages ("open.T_map_world.pose").
Result<Vec3> FromProto(const pb::Vector3& v, const std::string& path);
/// The quaternion must be finite and within 1e-3 of unit norm. It is
/// normalized when off by more than 1e-12, else kept bit-exact (ToProto ->
/// FromProto round-trips exactly).
Result<Quat> FromProto(const pb::Quaternion& q, const std::string& path);
Result<SE3d> FromProto(const pb::Pose& p, const std::string& path);
/// Scale 0 is read as 1; otherwise it must be in [kMinSim3Scale,
/// kMaxSim3Scale]; |position| <= kMaxAbsPositionM.
Result<Sim3d> FromProto(const pb::Sim3& s, const std::string& path);
Result<CameraCalibration> FromProto(const pb::CameraCalibration& c, const std::string& path);
/// Noise values finite and in (0, kMaxImuNoise], rate in (0, kMaxImuRateHz].
Result<ImuNoise> FromProto(const pb::ImuNoise& n, const std::string& path);
/// Finite gyro and accel within kMaxAbsGyroRadPerS / kMaxAbsAccelMPerS2.
Result<ImuSample> FromProto(const pb::ImuSample& s, const std::string& path);
Result<Mat6> CovarianceFromProto(const google::protobuf::RepeatedField<double>& c,
                                 const std::string& path);

/// An initial state (what Estimator::InitializeFromState takes): the IMU
/// state and, when the message gives sigmas, the 15 standard deviations.
struct InitialStateValue {
  int64_t t_ns = 0;  ///< imu clock
  SE3d T_world_imu;
  Vec3 v_world_imu = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
  /// Empty or 15 values [orientation(3) rad, position(3) m, velocity(3) m/s,
  /// gyro bias(3) rad/s, accel bias(3) m/s^2].
  std::vector<double> sigmas;
};
void ToProto(const InitialStateValue& s, pb::InitialState* out);
/// sigmas: empty or 15 values, finite and > 0 (orientation as the local
/// error-state perturbation, in the IMU frame).
Result<InitialStateValue> FromProto(const pb::InitialState& s, const std::string& path);

}  // namespace nerfvins::service
