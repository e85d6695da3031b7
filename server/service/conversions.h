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
/// `path` names the field in messages ("open.T_map_world.pose").
Result<Vec3> FromProto(const pb::Vector3& v, const std::string& path);
/// The quaternion must be finite and within 1e-3 of unit norm. It is
/// normalized when off by more than 1e-12, else kept bit-exact (ToProto ->
/// FromProto round-trips exactly).
Result<Quat> FromProto(const pb::Quaternion& q, const std::string& path);
Result<SE3d> FromProto(const pb::Pose& p, const std::string& path);
/// Scale 0 is read as 1; otherwise it must be finite and > 0.
Result<Sim3d> FromProto(const pb::Sim3& s, const std::string& path);
Result<CameraCalibration> FromProto(const pb::CameraCalibration& c, const std::string& path);
/// Noise values finite and >= 0 (densities > 0), rate finite and > 0.
Result<ImuNoise> FromProto(const pb::ImuNoise& n, const std::string& path);
/// Finite gyro and accel.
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
