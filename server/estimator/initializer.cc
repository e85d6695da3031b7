#include "server/estimator/initializer.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace nerfvins::estimator {

Status InitializerOptions::Validate(const std::string& prefix) const {
  auto err = [&](const std::string& field, const std::string& rule, double v) {
    std::ostringstream os;
    os << prefix << "." << field << " must be " << rule << ", got " << v;
    return InvalidArgumentError(os.str());
  };
  // Upper bounds: session overrides come from clients (issue 17); the
  // window is the IMU the initializer buffers.
  if (!(window_s > 0 && window_s <= 10)) return err("window_s", "in (0, 10]", window_s);
  if (!(still_accel_std > 0 && still_accel_std <= 100))
    return err("still_accel_std", "in (0, 100]", still_accel_std);
  if (!(still_gyro_std > 0 && still_gyro_std <= 100))
    return err("still_gyro_std", "in (0, 100]", still_gyro_std);
  if (!std::isfinite(jerk_accel_std)) return err("jerk_accel_std", "finite", jerk_accel_std);
  if (require_jerk && !(jerk_accel_std > still_accel_std))
    return err("jerk_accel_std", "> still_accel_std", jerk_accel_std);
  if (!(sigma_tilt_rad >= 0)) return err("sigma_tilt_rad", ">= 0", sigma_tilt_rad);
  if (!(sigma_yaw_rad > 0)) return err("sigma_yaw_rad", "> 0", sigma_yaw_rad);
  if (!(sigma_position_m > 0)) return err("sigma_position_m", "> 0", sigma_position_m);
  if (!(sigma_velocity_mps > 0)) return err("sigma_velocity_mps", "> 0", sigma_velocity_mps);
  if (!(sigma_gyro_bias > 0)) return err("sigma_gyro_bias", "> 0", sigma_gyro_bias);
  if (!(sigma_accel_bias > 0)) return err("sigma_accel_bias", "> 0", sigma_accel_bias);
  for (const auto& [name, v] :
       {std::pair{"sigma_tilt_rad", sigma_tilt_rad}, std::pair{"sigma_yaw_rad", sigma_yaw_rad},
        std::pair{"sigma_position_m", sigma_position_m},
        std::pair{"sigma_velocity_mps", sigma_velocity_mps},
        std::pair{"sigma_gyro_bias", sigma_gyro_bias},
        std::pair{"sigma_accel_bias", sigma_accel_bias}})
    if (!(v <= 1e3)) return err(name, "<= 1000", v);
  return Status::Ok();
}

InitialStateSigmas InitialSigmasOf(const InitializerOptions& o) {
  InitialStateSigmas s;
  s.tilt_rad = o.sigma_tilt_rad;
  s.yaw_rad = o.sigma_yaw_rad;
  s.position_m = o.sigma_position_m;
  s.velocity_mps = o.sigma_velocity_mps;
  s.gyro_bias_radps = o.sigma_gyro_bias;
  s.accel_bias_mps2 = o.sigma_accel_bias;
  return s;
}

Mat3 GravityAlignedRotation(const Vec3& accel_mean) {
  const Vec3 z = accel_mean.normalized();  // world z in imu
  Vec3 x = Vec3::UnitX() - z * z.x();      // imu x projected on the horizontal plane
  if (x.norm() < 1e-6) {
    x = Vec3::UnitY() - z * z.y();
  }
  x.normalize();
  const Vec3 y = z.cross(x);
  Mat3 R_imu_world;
  R_imu_world.col(0) = x;
  R_imu_world.col(1) = y;
  R_imu_world.col(2) = z;
  return R_imu_world.transpose();
}

namespace {

struct WindowStats {
  int n = 0;
  Vec3 accel_mean = Vec3::Zero();
  Vec3 gyro_mean = Vec3::Zero();
  double accel_std = 0;
  double gyro_std = 0;
};

WindowStats Stats(const std::deque<ImuSample>& imu, int64_t t0, int64_t t1) {
  WindowStats s;
  auto first = std::lower_bound(imu.begin(), imu.end(), t0,
                                [](const ImuSample& a, int64_t t) { return a.t_ns < t; });
  for (auto it = first; it != imu.end() && it->t_ns <= t1; ++it) {
    s.accel_mean += it->accel;
    s.gyro_mean += it->gyro;
    ++s.n;
  }
  if (s.n == 0) return s;
  s.accel_mean /= s.n;
  s.gyro_mean /= s.n;
  double va = 0, vg = 0;
  for (auto it = first; it != imu.end() && it->t_ns <= t1; ++it) {
    va += (it->accel - s.accel_mean).squaredNorm();
    vg += (it->gyro - s.gyro_mean).squaredNorm();
  }
  s.accel_std = std::sqrt(va / s.n);
  s.gyro_std = std::sqrt(vg / s.n);
  return s;
}

}  // namespace

std::optional<InitialState> StaticInitializer::FromStillWindow(const std::deque<ImuSample>& imu,
                                                               int64_t t0, int64_t t1) const {
  const WindowStats s = Stats(imu, t0, t1);
  if (s.n < 10 || s.accel_mean.norm() < 1e-3) return std::nullopt;
  InitialState out;
  out.t_ns = t1;
  out.x.R_world_imu = GravityAlignedRotation(s.accel_mean);
  out.x.bias_gyro = s.gyro_mean;
  out.x.bias_accel.setZero();
  const Vec3 u = s.accel_mean.normalized();
  const double g2 = s.accel_mean.squaredNorm();
  const Mat3 A = Skew(s.accel_mean) / g2;
  const double sba2 = options_.sigma_accel_bias * options_.sigma_accel_bias;
  const double window = static_cast<double>(t1 - t0) * 1e-9;
  const double sbg = std::max(options_.sigma_gyro_bias,
                              noise_.gyro_noise_density / std::sqrt(std::max(window, 1e-3)));
  Mat15 P = Mat15::Zero();
  const Mat3 uuT = u * u.transpose();
  P.block<3, 3>(0, 0) =
      sba2 * A * A.transpose() + options_.sigma_yaw_rad * options_.sigma_yaw_rad * uuT +
      options_.sigma_tilt_rad * options_.sigma_tilt_rad * (Mat3::Identity() - uuT);
  P.block<3, 3>(0, 12) = sba2 * A;
  P.block<3, 3>(12, 0) = sba2 * A.transpose();
  P.block<3, 3>(12, 12) = sba2 * Mat3::Identity();
  P.block<3, 3>(3, 3) = std::pow(options_.sigma_position_m, 2) * Mat3::Identity();
  P.block<3, 3>(6, 6) = std::pow(options_.sigma_velocity_mps, 2) * Mat3::Identity();
  P.block<3, 3>(9, 9) = sbg * sbg * Mat3::Identity();
  out.P = P;
  return out;
}

std::optional<InitialState> StaticInitializer::TryInitialize(const std::deque<ImuSample>& imu,
                                                             std::string* why) const {
  auto say = [&](const std::string& s) {
    if (why) *why = s;
    return std::nullopt;
  };
  if (imu.empty()) return say("no IMU data");
  const int64_t w = static_cast<int64_t>(std::llround(options_.window_s * 1e9));
  const int64_t t = imu.back().t_ns;
  const int64_t need = options_.require_jerk ? 2 * w : w;
  if (t - imu.front().t_ns < need) return say("collecting IMU for the initialization windows");
  const WindowStats newest = Stats(imu, t - w, t);
  std::ostringstream os;
  os.precision(3);
  if (!options_.require_jerk) {
    if (newest.accel_std > options_.still_accel_std || newest.gyro_std > options_.still_gyro_std) {
      os << "not still: accel std " << newest.accel_std << " m/s^2 (max "
         << options_.still_accel_std << "), gyro std " << newest.gyro_std << " rad/s (max "
         << options_.still_gyro_std << ")";
      return say(os.str());
    }
    return FromStillWindow(imu, t - w, t);
  }
  const WindowStats older = Stats(imu, t - 2 * w, t - w);
  if (older.accel_std > options_.still_accel_std || older.gyro_std > options_.still_gyro_std) {
    os << "waiting for a still period: accel std " << older.accel_std << " m/s^2 (max "
       << options_.still_accel_std << ")";
    return say(os.str());
  }
  if (newest.accel_std < options_.jerk_accel_std) {
    os << "still; waiting for a jerk: accel std " << newest.accel_std << " m/s^2 (need "
       << options_.jerk_accel_std << ")";
    return say(os.str());
  }
  return FromStillWindow(imu, t - 2 * w, t - w);
}

}  // namespace nerfvins::estimator
