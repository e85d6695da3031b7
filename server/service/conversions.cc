#include "server/service/conversions.h"

#include <cmath>
#include <sstream>

namespace nerfvins::service {

namespace {

std::string Num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

Status CheckFinite(double v, const std::string& path) {
  if (!std::isfinite(v)) return InvalidArgumentError(path + " must be finite, got " + Num(v));
  return Status::Ok();
}

Status CheckAbsMax(double v, double max, const std::string& path, const char* unit) {
  if (!std::isfinite(v) || std::fabs(v) > max)
    return InvalidArgumentError(path + " must be finite and within +-" + Num(max) + " " + unit +
                                ", got " + Num(v));
  return Status::Ok();
}

Status CheckVecMax(const Vec3& v, double max, const std::string& path, const char* unit) {
  NV_RETURN_IF_ERROR(CheckAbsMax(v.x(), max, path + ".x", unit));
  NV_RETURN_IF_ERROR(CheckAbsMax(v.y(), max, path + ".y", unit));
  return CheckAbsMax(v.z(), max, path + ".z", unit);
}

}  // namespace

// ---- library -> proto -------------------------------------------------------

void ToProto(const Vec3& v, pb::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

void ToProto(const Quat& q, pb::Quaternion* out) {
  out->set_x(q.x());
  out->set_y(q.y());
  out->set_z(q.z());
  out->set_w(q.w());
}

void ToProto(const SE3d& T, pb::Pose* out) {
  ToProto(T.p(), out->mutable_position());
  ToProto(T.q(), out->mutable_orientation());
}

void ToProto(const Sim3d& T, pb::Sim3* out) {
  out->set_scale(T.scale());
  ToProto(T.p(), out->mutable_pose()->mutable_position());
  ToProto(T.q(), out->mutable_pose()->mutable_orientation());
}

void ToProto(const CameraCalibration& calib, pb::CameraCalibration* out) {
  const Camera& cam = calib.camera;
  switch (cam.model()) {
    case DistortionModel::kNone:
      out->set_model(pb::CameraCalibration::PINHOLE);
      break;
    case DistortionModel::kRadtan:
      out->set_model(pb::CameraCalibration::PINHOLE_RADTAN);
      break;
    case DistortionModel::kEquidistant:
      out->set_model(pb::CameraCalibration::PINHOLE_EQUIDISTANT);
      break;
  }
  out->set_width(cam.width());
  out->set_height(cam.height());
  out->set_fx(cam.fx());
  out->set_fy(cam.fy());
  out->set_cx(cam.cx());
  out->set_cy(cam.cy());
  out->clear_distortion();
  if (cam.model() != DistortionModel::kNone) {
    const Vec4 d = cam.distortion();
    for (int i = 0; i < 4; ++i) out->add_distortion(d[i]);
  }
  ToProto(calib.T_imu_cam, out->mutable_t_imu_cam());
  out->set_time_offset_s(calib.time_offset_s);
}

void ToProto(const ImuNoise& noise, pb::ImuNoise* out) {
  out->set_gyro_noise_density(noise.gyro_noise_density);
  out->set_gyro_random_walk(noise.gyro_random_walk);
  out->set_accel_noise_density(noise.accel_noise_density);
  out->set_accel_random_walk(noise.accel_random_walk);
  out->set_rate_hz(noise.rate_hz);
}

void ToProto(const ImuSample& s, pb::ImuSample* out) {
  out->set_t_ns(s.t_ns);
  ToProto(s.gyro, out->mutable_gyro());
  ToProto(s.accel, out->mutable_accel());
}

void ToProto(const InitialStateValue& s, pb::InitialState* out) {
  out->set_t_ns(s.t_ns);
  ToProto(s.T_world_imu, out->mutable_t_world_imu());
  ToProto(s.v_world_imu, out->mutable_v_world_imu());
  ToProto(s.bias_gyro, out->mutable_gyro_bias());
  ToProto(s.bias_accel, out->mutable_accel_bias());
  out->clear_sigmas();
  for (double v : s.sigmas) out->add_sigmas(v);
}

void CovarianceToProto(const Mat6& P, google::protobuf::RepeatedField<double>* out) {
  out->Clear();
  out->Reserve(36);
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) out->Add(P(r, c));
}

// ---- proto -> library -------------------------------------------------------

Result<Vec3> FromProto(const pb::Vector3& v, const std::string& path) {
  NV_RETURN_IF_ERROR(CheckFinite(v.x(), path + ".x"));
  NV_RETURN_IF_ERROR(CheckFinite(v.y(), path + ".y"));
  NV_RETURN_IF_ERROR(CheckFinite(v.z(), path + ".z"));
  return Vec3(v.x(), v.y(), v.z());
}

Result<Quat> FromProto(const pb::Quaternion& q, const std::string& path) {
  NV_RETURN_IF_ERROR(CheckFinite(q.x(), path + ".x"));
  NV_RETURN_IF_ERROR(CheckFinite(q.y(), path + ".y"));
  NV_RETURN_IF_ERROR(CheckFinite(q.z(), path + ".z"));
  NV_RETURN_IF_ERROR(CheckFinite(q.w(), path + ".w"));
  Quat out(q.w(), q.x(), q.y(), q.z());
  const double n = out.norm();
  if (std::fabs(n - 1.0) > 1e-3) {
    return InvalidArgumentError(path +
                                " must be a unit quaternion (norm within 1e-3 of 1), got norm " +
                                Num(n) + (n == 0.0 ? " (unset?)" : ""));
  }
  // Renormalize only what is off by more than rounding, so values written by
  // ToProto read back bit-exactly (normalizing a unit quaternion again can
  // change its last bits).
  if (std::fabs(n - 1.0) > 1e-12) out.normalize();
  return out;
}

Result<SE3d> FromProto(const pb::Pose& p, const std::string& path) {
  NV_ASSIGN_OR_RETURN(const Vec3 t, FromProto(p.position(), path + ".position"));
  NV_ASSIGN_OR_RETURN(const Quat q, FromProto(p.orientation(), path + ".orientation"));
  return SE3d::FromUnitQuaternion(q, t);  // unit within 1e-12 (see above)
}

Result<Sim3d> FromProto(const pb::Sim3& s, const std::string& path) {
  double scale = s.scale();
  NV_RETURN_IF_ERROR(CheckFinite(scale, path + ".scale"));
  if (scale == 0.0) scale = 1.0;
  if (!(scale >= kMinSim3Scale && scale <= kMaxSim3Scale))
    return InvalidArgumentError(path + ".scale must be in [" + Num(kMinSim3Scale) + ", " +
                                Num(kMaxSim3Scale) + "] (0 = 1), got " + Num(scale));
  NV_ASSIGN_OR_RETURN(const SE3d T, FromProto(s.pose(), path + ".pose"));
  NV_RETURN_IF_ERROR(CheckVecMax(T.p(), kMaxAbsPositionM, path + ".pose.position", "m"));
  return Sim3d(scale, T.q(), T.p());
}

Result<CameraCalibration> FromProto(const pb::CameraCalibration& c, const std::string& path) {
  DistortionModel model = DistortionModel::kNone;
  switch (c.model()) {
    case pb::CameraCalibration::PINHOLE:
      model = DistortionModel::kNone;
      break;
    case pb::CameraCalibration::PINHOLE_RADTAN:
      model = DistortionModel::kRadtan;
      break;
    case pb::CameraCalibration::PINHOLE_EQUIDISTANT:
      model = DistortionModel::kEquidistant;
      break;
    default:
      return InvalidArgumentError(
          path + ".model must be PINHOLE, PINHOLE_RADTAN or PINHOLE_EQUIDISTANT, got " +
          std::to_string(static_cast<int>(c.model())));
  }
  Vec4 d = Vec4::Zero();
  if (model == DistortionModel::kNone) {
    if (c.distortion_size() != 0 && c.distortion_size() != 4)
      return InvalidArgumentError(path + ".distortion must be empty for PINHOLE, got " +
                                  std::to_string(c.distortion_size()) + " values");
  } else if (c.distortion_size() != 4) {
    return InvalidArgumentError(path + ".distortion must have 4 values for " +
                                pb::CameraCalibration::Model_Name(c.model()) + ", got " +
                                std::to_string(c.distortion_size()));
  }
  for (int i = 0; i < c.distortion_size(); ++i) {
    NV_RETURN_IF_ERROR(
        CheckFinite(c.distortion(i), path + ".distortion[" + std::to_string(i) + "]"));
    d[i] = c.distortion(i);
  }
  if (c.width() <= 0 || c.height() <= 0 || c.width() > 16384 || c.height() > 16384) {
    return InvalidArgumentError(path + ".width/height must be in [1, 16384], got " +
                                std::to_string(c.width()) + "x" + std::to_string(c.height()));
  }
  for (const auto& [v, name] : {std::pair{c.fx(), "fx"}, std::pair{c.fy(), "fy"}}) {
    if (!std::isfinite(v) || v < kMinFocalPx || v > kMaxFocalPx)
      return InvalidArgumentError(path + "." + name + " must be in [" + Num(kMinFocalPx) + ", " +
                                  Num(kMaxFocalPx) + "] px, got " + Num(v));
  }
  if (!std::isfinite(c.cx()) || c.cx() < -c.width() || c.cx() > 2.0 * c.width())
    return InvalidArgumentError(path + ".cx must be in [-width, 2 width] px, got " + Num(c.cx()));
  if (!std::isfinite(c.cy()) || c.cy() < -c.height() || c.cy() > 2.0 * c.height())
    return InvalidArgumentError(path + ".cy must be in [-height, 2 height] px, got " + Num(c.cy()));
  for (int i = 0; i < 4; ++i)
    NV_RETURN_IF_ERROR(
        CheckAbsMax(d[i], kMaxAbsDistortion, path + ".distortion[" + std::to_string(i) + "]", ""));
  Result<Camera> cam =
      Camera::Create(c.width(), c.height(), c.fx(), c.fy(), c.cx(), c.cy(), model, d);
  if (!cam.ok()) return InvalidArgumentError(path + ": " + cam.status().message());
  CameraCalibration out;
  out.camera = *cam;
  NV_ASSIGN_OR_RETURN(out.T_imu_cam, FromProto(c.t_imu_cam(), path + ".T_imu_cam"));
  NV_RETURN_IF_ERROR(
      CheckVecMax(out.T_imu_cam.p(), kMaxImuCamDistanceM, path + ".T_imu_cam.position", "m"));
  NV_RETURN_IF_ERROR(CheckFinite(c.time_offset_s(), path + ".time_offset_s"));
  if (std::fabs(c.time_offset_s()) > 1.0)
    return InvalidArgumentError(path + ".time_offset_s must be within [-1, 1] s, got " +
                                Num(c.time_offset_s()));
  out.time_offset_s = c.time_offset_s();
  return out;
}

Result<ImuNoise> FromProto(const pb::ImuNoise& n, const std::string& path) {
  auto positive = [&](double v, const char* name, double max) -> Status {
    if (!std::isfinite(v) || !(v > 0.0) || v > max)
      return InvalidArgumentError(path + "." + name + " must be finite and in (0, " + Num(max) +
                                  "], got " + Num(v));
    return Status::Ok();
  };
  NV_RETURN_IF_ERROR(positive(n.gyro_noise_density(), "gyro_noise_density", kMaxImuNoise));
  NV_RETURN_IF_ERROR(positive(n.gyro_random_walk(), "gyro_random_walk", kMaxImuNoise));
  NV_RETURN_IF_ERROR(positive(n.accel_noise_density(), "accel_noise_density", kMaxImuNoise));
  NV_RETURN_IF_ERROR(positive(n.accel_random_walk(), "accel_random_walk", kMaxImuNoise));
  NV_RETURN_IF_ERROR(positive(n.rate_hz(), "rate_hz", kMaxImuRateHz));
  ImuNoise out;
  out.gyro_noise_density = n.gyro_noise_density();
  out.gyro_random_walk = n.gyro_random_walk();
  out.accel_noise_density = n.accel_noise_density();
  out.accel_random_walk = n.accel_random_walk();
  out.rate_hz = n.rate_hz();
  return out;
}

Result<ImuSample> FromProto(const pb::ImuSample& s, const std::string& path) {
  ImuSample out;
  out.t_ns = s.t_ns();
  NV_ASSIGN_OR_RETURN(out.gyro, FromProto(s.gyro(), path + ".gyro"));
  NV_ASSIGN_OR_RETURN(out.accel, FromProto(s.accel(), path + ".accel"));
  NV_RETURN_IF_ERROR(CheckVecMax(out.gyro, kMaxAbsGyroRadPerS, path + ".gyro", "rad/s"));
  NV_RETURN_IF_ERROR(CheckVecMax(out.accel, kMaxAbsAccelMPerS2, path + ".accel", "m/s^2"));
  return out;
}

Result<Mat6> CovarianceFromProto(const google::protobuf::RepeatedField<double>& c,
                                 const std::string& path) {
  if (c.size() != 36)
    return InvalidArgumentError(path + " must have 36 values, got " + std::to_string(c.size()));
  Mat6 P;
  for (int i = 0; i < 36; ++i) {
    NV_RETURN_IF_ERROR(CheckFinite(c.Get(i), path + "[" + std::to_string(i) + "]"));
    P(i / 6, i % 6) = c.Get(i);
  }
  return P;
}

Result<InitialStateValue> FromProto(const pb::InitialState& s, const std::string& path) {
  InitialStateValue out;
  out.t_ns = s.t_ns();
  NV_ASSIGN_OR_RETURN(out.T_world_imu, FromProto(s.t_world_imu(), path + ".T_world_imu"));
  NV_ASSIGN_OR_RETURN(out.v_world_imu, FromProto(s.v_world_imu(), path + ".v_world_imu"));
  NV_ASSIGN_OR_RETURN(out.bias_gyro, FromProto(s.gyro_bias(), path + ".gyro_bias"));
  NV_ASSIGN_OR_RETURN(out.bias_accel, FromProto(s.accel_bias(), path + ".accel_bias"));
  NV_RETURN_IF_ERROR(
      CheckVecMax(out.T_world_imu.p(), kMaxAbsPositionM, path + ".T_world_imu.position", "m"));
  NV_RETURN_IF_ERROR(
      CheckVecMax(out.v_world_imu, kMaxAbsVelocityMPerS, path + ".v_world_imu", "m/s"));
  NV_RETURN_IF_ERROR(CheckVecMax(out.bias_gyro, kMaxAbsGyroBias, path + ".gyro_bias", "rad/s"));
  NV_RETURN_IF_ERROR(CheckVecMax(out.bias_accel, kMaxAbsAccelBias, path + ".accel_bias", "m/s^2"));
  if (s.sigmas_size() != 0 && s.sigmas_size() != 15)
    return InvalidArgumentError(path + ".sigmas must be empty or have 15 values, got " +
                                std::to_string(s.sigmas_size()));
  for (int i = 0; i < s.sigmas_size(); ++i) {
    const double v = s.sigmas(i);
    if (!std::isfinite(v) || !(v > 0.0) || v > kMaxSigma)
      return InvalidArgumentError(path + ".sigmas[" + std::to_string(i) + "] must be in (0, " +
                                  Num(kMaxSigma) + "], got " + Num(v));
    out.sigmas.push_back(v);
  }
  return out;
}

}  // namespace nerfvins::service
