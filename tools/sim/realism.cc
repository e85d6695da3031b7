#include "tools/sim/realism.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"
#include "tools/sim/random.h"

namespace nerfvins::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

std::string G17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

Status Range(const std::string& key, double v, double lo, double hi, bool lo_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (ok) return Status::Ok();
  return InvalidArgumentError("realism." + key + " must be in " + (lo_open ? "(" : "[") + Num(lo) +
                              ", " + Num(hi) + "], got " + Num(v));
}

Status IntRange(const std::string& key, int v, int lo, int hi) {
  if (v >= lo && v <= hi) return Status::Ok();
  return InvalidArgumentError("realism." + key + " must be in [" + std::to_string(lo) + ", " +
                              std::to_string(hi) + "], got " + std::to_string(v));
}

// Stream indices of DeriveSeed(seed, .) for the draws (fixed forever: the
// same seed must keep giving the same run).
enum Stream : uint64_t {
  kStreamImu = 101,
  kStreamCalib = 102,
  kStreamCamera = 103,
  kStreamPrnu = 104,
  kStreamFrames = 105,
  kStreamImuJitter = 106,
  kStreamCamJitter = 107,
};

std::string Vec(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (int i = 0; i < v.size(); ++i) s += (i ? ", " : "") + G17(v[i]);
  return s + "]";
}

std::string Matrix(const Mat3& M, const std::string& indent) {
  std::string s;
  for (int r = 0; r < 3; ++r)
    s += "\n" + indent + "- " + Vec(Eigen::VectorXd(M.row(r).transpose()));
  return s;
}

}  // namespace

Status RealismOptions::Validate() const {
  const ExposureOptions& e = camera.exposure;
  NV_RETURN_IF_ERROR(
      Range("camera.exposure.min_exposure_ms", e.min_exposure_ms, 0.0, 1000.0, true));
  NV_RETURN_IF_ERROR(
      Range("camera.exposure.max_exposure_ms", e.max_exposure_ms, e.min_exposure_ms, 1000.0));
  NV_RETURN_IF_ERROR(Range("camera.exposure.min_gain", e.min_gain, 0.0, 64.0, true));
  NV_RETURN_IF_ERROR(Range("camera.exposure.max_gain", e.max_gain, e.min_gain, 64.0));
  NV_RETURN_IF_ERROR(Range("camera.exposure.exposure_ms", e.exposure_ms, 0.0, 1000.0, true));
  NV_RETURN_IF_ERROR(Range("camera.exposure.gain", e.gain, 0.0, 64.0, true));
  NV_RETURN_IF_ERROR(Range("camera.exposure.target_mean", e.target_mean, 0.0, 1.0, true));
  NV_RETURN_IF_ERROR(Range("camera.exposure.ae_rate", e.ae_rate, 0.0, 1.0, true));
  NV_RETURN_IF_ERROR(IntRange("camera.exposure.ae_latency_frames", e.ae_latency_frames, 1, 8));
  NV_RETURN_IF_ERROR(Range("camera.exposure.saturation_exposure_ms", e.saturation_exposure_ms, 0.0,
                           10000.0, true));
  const MotionBlurOptions& b = camera.motion_blur;
  NV_RETURN_IF_ERROR(Range("camera.motion_blur.max_step_px", b.max_step_px, 0.0, 10.0, true));
  NV_RETURN_IF_ERROR(IntRange("camera.motion_blur.max_samples", b.max_samples, 1, 512));
  const RollingShutterOptions& rs = camera.rolling_shutter;
  NV_RETURN_IF_ERROR(Range("camera.rolling_shutter.readout_ms", rs.readout_ms, 0.0, 100.0));
  NV_RETURN_IF_ERROR(IntRange("camera.rolling_shutter.min_bands", rs.min_bands, 1, 4096));
  const SensorOptions& s = camera.sensor;
  NV_RETURN_IF_ERROR(Range("camera.sensor.full_well_e", s.full_well_e, 100.0, 1e6));
  NV_RETURN_IF_ERROR(IntRange("camera.sensor.adc_bits", s.adc_bits, 8, 16));
  NV_RETURN_IF_ERROR(Range("camera.sensor.read_noise_dn", s.read_noise_dn, 0.0, 100.0));
  NV_RETURN_IF_ERROR(Range("camera.sensor.prnu", s.prnu, 0.0, 0.1));
  const OpticsOptions& o = camera.optics;
  NV_RETURN_IF_ERROR(Range("camera.optics.vignetting", o.vignetting, 0.0, 0.9));
  NV_RETURN_IF_ERROR(Range("camera.optics.white_balance_sigma", o.white_balance_sigma, 0.0, 0.5));
  NV_RETURN_IF_ERROR(IntRange("camera.optics.jpeg_quality", o.jpeg_quality, 0, 100));
  NV_RETURN_IF_ERROR(Range("imu.gyro_bias_sigma", imu.gyro_bias_sigma, 0.0, 10.0));
  NV_RETURN_IF_ERROR(Range("imu.accel_bias_sigma", imu.accel_bias_sigma, 0.0, 10.0));
  NV_RETURN_IF_ERROR(Range("imu.scale_sigma", imu.scale_sigma, 0.0, 0.1));
  NV_RETURN_IF_ERROR(Range("imu.misalignment_sigma_deg", imu.misalignment_sigma_deg, 0.0, 5.0));
  NV_RETURN_IF_ERROR(Range("imu.gyro_lsb", imu.gyro_lsb, 0.0, 1.0));
  NV_RETURN_IF_ERROR(Range("imu.accel_lsb", imu.accel_lsb, 0.0, 10.0));
  NV_RETURN_IF_ERROR(Range("imu.imu_jitter_us", imu.imu_jitter_us, 0.0, 10000.0));
  NV_RETURN_IF_ERROR(Range("imu.cam_jitter_us", imu.cam_jitter_us, 0.0, 10000.0));
  NV_RETURN_IF_ERROR(Range("imu.noise_factor", imu.noise_factor, 1.0, 100.0));
  const CalibrationErrorOptions& c = calibration;
  NV_RETURN_IF_ERROR(Range("calibration.rotation_deg", c.rotation_deg, 0.0, 10.0));
  NV_RETURN_IF_ERROR(Range("calibration.translation_m", c.translation_m, 0.0, 0.5));
  NV_RETURN_IF_ERROR(Range("calibration.time_offset_s", c.time_offset_s, 0.0, 0.1));
  NV_RETURN_IF_ERROR(Range("calibration.focal_rel", c.focal_rel, 0.0, 0.2));
  NV_RETURN_IF_ERROR(Range("calibration.principal_point_px", c.principal_point_px, 0.0, 20.0));
  NV_RETURN_IF_ERROR(Range("calibration.distortion_rel", c.distortion_rel, 0.0, 1.0));
  return Status::Ok();
}

Result<RealismOptions> RealismPreset(const std::string& name) {
  RealismOptions o;  // the defaults are the d455 values
  o.preset = name;
  if (name == "clean") {
    o.enabled = false;
    return o;
  }
  if (name == "d455") {
    o.enabled = true;
    return o;
  }
  if (name == "phone") {
    o.enabled = true;
    o.camera.rolling_shutter.readout_ms = 25.0;
    o.camera.rolling_shutter.min_bands = 16;
    o.camera.sensor.full_well_e = 4500.0;
    o.camera.sensor.read_noise_dn = 2.0;
    o.camera.sensor.prnu = 0.008;
    o.camera.optics.vignetting = 0.35;
    o.camera.exposure.max_exposure_ms = 20.0;
    o.camera.exposure.saturation_exposure_ms = 4.0;
    o.imu.gyro_bias_sigma = 0.005;
    o.imu.accel_bias_sigma = 0.08;
    o.imu.gyro_lsb = 0.061 * kDeg;         // 16 bit at +-2000 deg/s
    o.imu.accel_lsb = 0.000244 * 9.80665;  // 16 bit at +-8 g
    o.imu.imu_jitter_us = 200.0;
    o.imu.cam_jitter_us = 500.0;
    return o;
  }
  return InvalidArgumentError("realism must be one of clean | d455 | phone, got '" + name + "'");
}

Status ApplyRealismYaml(const std::string& yaml, const std::string& origin,
                        RealismOptions* options) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(yaml, origin));
  RealismOptions o = *options;
  auto ctx = [&](const Status& s) { return s.ok() ? s : s.WithContext(origin); };
  YamlReader r(root, "");
  YamlReader cam, exp, blur, rs, sensor, optics, imu, calib;
  NV_RETURN_IF_ERROR(ctx(r.Child("camera", &cam)));
  NV_RETURN_IF_ERROR(ctx(cam.Child("exposure", &exp)));
  ExposureOptions& e = o.camera.exposure;
  NV_RETURN_IF_ERROR(ctx(exp.Get("auto", &e.auto_exposure)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("exposure_ms", &e.exposure_ms)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("gain", &e.gain)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("min_exposure_ms", &e.min_exposure_ms)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("max_exposure_ms", &e.max_exposure_ms)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("min_gain", &e.min_gain)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("max_gain", &e.max_gain)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("target_mean", &e.target_mean)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("ae_rate", &e.ae_rate)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("ae_latency_frames", &e.ae_latency_frames)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("ae_preroll", &e.ae_preroll)));
  NV_RETURN_IF_ERROR(ctx(exp.Get("saturation_exposure_ms", &e.saturation_exposure_ms)));
  NV_RETURN_IF_ERROR(ctx(exp.Finish()));
  NV_RETURN_IF_ERROR(ctx(cam.Child("motion_blur", &blur)));
  NV_RETURN_IF_ERROR(ctx(blur.Get("enabled", &o.camera.motion_blur.enabled)));
  NV_RETURN_IF_ERROR(ctx(blur.Get("max_step_px", &o.camera.motion_blur.max_step_px)));
  NV_RETURN_IF_ERROR(ctx(blur.Get("max_samples", &o.camera.motion_blur.max_samples)));
  NV_RETURN_IF_ERROR(ctx(blur.Finish()));
  NV_RETURN_IF_ERROR(ctx(cam.Child("rolling_shutter", &rs)));
  NV_RETURN_IF_ERROR(ctx(rs.Get("readout_ms", &o.camera.rolling_shutter.readout_ms)));
  NV_RETURN_IF_ERROR(ctx(rs.Get("min_bands", &o.camera.rolling_shutter.min_bands)));
  NV_RETURN_IF_ERROR(ctx(rs.Finish()));
  NV_RETURN_IF_ERROR(ctx(cam.Child("sensor", &sensor)));
  SensorOptions& s = o.camera.sensor;
  NV_RETURN_IF_ERROR(ctx(sensor.Get("noise", &s.noise)));
  NV_RETURN_IF_ERROR(ctx(sensor.Get("full_well_e", &s.full_well_e)));
  NV_RETURN_IF_ERROR(ctx(sensor.Get("adc_bits", &s.adc_bits)));
  NV_RETURN_IF_ERROR(ctx(sensor.Get("read_noise_dn", &s.read_noise_dn)));
  NV_RETURN_IF_ERROR(ctx(sensor.Get("prnu", &s.prnu)));
  NV_RETURN_IF_ERROR(ctx(sensor.Finish()));
  NV_RETURN_IF_ERROR(ctx(cam.Child("optics", &optics)));
  OpticsOptions& op = o.camera.optics;
  NV_RETURN_IF_ERROR(ctx(optics.Get("vignetting", &op.vignetting)));
  NV_RETURN_IF_ERROR(ctx(optics.Get("white_balance_sigma", &op.white_balance_sigma)));
  NV_RETURN_IF_ERROR(ctx(optics.Get("srgb", &op.srgb)));
  NV_RETURN_IF_ERROR(ctx(optics.Get("jpeg_quality", &op.jpeg_quality)));
  NV_RETURN_IF_ERROR(ctx(optics.Finish()));
  NV_RETURN_IF_ERROR(ctx(cam.Finish()));
  NV_RETURN_IF_ERROR(ctx(r.Child("imu", &imu)));
  ImuRealismOptions& i = o.imu;
  NV_RETURN_IF_ERROR(ctx(imu.Get("gyro_bias_sigma", &i.gyro_bias_sigma)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("accel_bias_sigma", &i.accel_bias_sigma)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("scale_sigma", &i.scale_sigma)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("misalignment_sigma_deg", &i.misalignment_sigma_deg)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("gyro_lsb", &i.gyro_lsb)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("accel_lsb", &i.accel_lsb)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("imu_jitter_us", &i.imu_jitter_us)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("cam_jitter_us", &i.cam_jitter_us)));
  NV_RETURN_IF_ERROR(ctx(imu.Get("noise_factor", &i.noise_factor)));
  NV_RETURN_IF_ERROR(ctx(imu.Finish()));
  NV_RETURN_IF_ERROR(ctx(r.Child("calibration", &calib)));
  CalibrationErrorOptions& c = o.calibration;
  NV_RETURN_IF_ERROR(ctx(calib.Get("rotation_deg", &c.rotation_deg)));
  NV_RETURN_IF_ERROR(ctx(calib.Get("translation_m", &c.translation_m)));
  NV_RETURN_IF_ERROR(ctx(calib.Get("time_offset_s", &c.time_offset_s)));
  NV_RETURN_IF_ERROR(ctx(calib.Get("focal_rel", &c.focal_rel)));
  NV_RETURN_IF_ERROR(ctx(calib.Get("principal_point_px", &c.principal_point_px)));
  NV_RETURN_IF_ERROR(ctx(calib.Get("distortion_rel", &c.distortion_rel)));
  NV_RETURN_IF_ERROR(ctx(calib.Finish()));
  NV_RETURN_IF_ERROR(ctx(r.Finish()));
  NV_RETURN_IF_ERROR(ctx(o.Validate()));
  *options = o;
  return Status::Ok();
}

Status ApplyRealismYamlFile(const std::string& path, RealismOptions* options) {
  std::ifstream in(path);
  if (!in) return NotFoundError("realism config '" + path + "' cannot be opened");
  std::stringstream ss;
  ss << in.rdbuf();
  return ApplyRealismYaml(ss.str(), path, options);
}

Mat3 RealismDraw::GyroMatrix() const {
  return Mat3::Identity() + Mat3(gyro_scale.asDiagonal()) + gyro_misalignment;
}

Mat3 RealismDraw::AccelMatrix() const {
  return Mat3::Identity() + Mat3(accel_scale.asDiagonal()) + accel_misalignment;
}

RealismDraw DrawRealism(const RealismOptions& o, uint64_t seed) {
  RealismDraw d;
  d.seed = seed;
  auto normal3 = [](GaussianRng& rng, double sigma) {
    const double x = rng.Normal(), y = rng.Normal(), z = rng.Normal();
    return Vec3(sigma * x, sigma * y, sigma * z);
  };
  auto off_diagonal = [](GaussianRng& rng, double sigma) {
    Mat3 M = Mat3::Zero();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        if (r != c) M(r, c) = sigma * rng.Normal();
    return M;
  };
  {
    GaussianRng rng(DeriveSeed(seed, kStreamImu));
    d.gyro_bias = normal3(rng, o.imu.gyro_bias_sigma);
    d.accel_bias = normal3(rng, o.imu.accel_bias_sigma);
    d.gyro_scale = normal3(rng, o.imu.scale_sigma);
    d.accel_scale = normal3(rng, o.imu.scale_sigma);
    d.gyro_misalignment = off_diagonal(rng, o.imu.misalignment_sigma_deg * kDeg);
    d.accel_misalignment = off_diagonal(rng, o.imu.misalignment_sigma_deg * kDeg);
  }
  {
    // Vectors: per-axis std sigma / sqrt(3), so that E|v|^2 = sigma^2.
    GaussianRng rng(DeriveSeed(seed, kStreamCalib));
    const CalibrationErrorOptions& c = o.calibration;
    d.calib_rotation = normal3(rng, c.rotation_deg * kDeg / std::sqrt(3.0));
    d.calib_translation = normal3(rng, c.translation_m / std::sqrt(3.0));
    d.calib_time_offset_s = c.time_offset_s * rng.Normal();
    const double f0 = rng.Normal(), f1 = rng.Normal();
    d.calib_focal = Vec2(c.focal_rel * f0, c.focal_rel * f1);
    const double p0 = rng.Normal(), p1 = rng.Normal();
    d.calib_principal_point = Vec2(c.principal_point_px * p0, c.principal_point_px * p1);
    for (int k = 0; k < 4; ++k) d.calib_distortion[k] = c.distortion_rel * rng.Normal();
  }
  {
    GaussianRng rng(DeriveSeed(seed, kStreamCamera));
    const double r = rng.Normal(), b = rng.Normal();
    const double s = o.camera.optics.white_balance_sigma;
    d.white_balance = Vec3(1.0 + s * r, 1.0, 1.0 + s * b);
  }
  d.prnu_seed = DeriveSeed(seed, kStreamPrnu);
  d.frame_noise_seed = DeriveSeed(seed, kStreamFrames);
  d.imu_jitter_seed = DeriveSeed(seed, kStreamImuJitter);
  d.cam_jitter_seed = DeriveSeed(seed, kStreamCamJitter);
  return d;
}

CameraCalibration PerturbCalibration(const CameraCalibration& truth, const RealismDraw& d) {
  CameraCalibration user = truth;
  // T_cam_imu_user = (Exp(rotation) R_cam_imu, p_cam_imu + translation).
  const SE3d T_cam_imu = truth.T_imu_cam.inverse();
  const Quat q_err = ExpQuat(d.calib_rotation);
  const SE3d T_cam_imu_user(q_err * T_cam_imu.q(), T_cam_imu.p() + d.calib_translation);
  user.T_imu_cam = T_cam_imu_user.inverse();
  user.time_offset_s = truth.time_offset_s + d.calib_time_offset_s;
  Vec8 p = truth.camera.params();
  p[0] *= 1.0 + d.calib_focal[0];
  p[1] *= 1.0 + d.calib_focal[1];
  p[2] += d.calib_principal_point[0];
  p[3] += d.calib_principal_point[1];
  for (int k = 0; k < 4; ++k) p[4 + k] *= 1.0 + d.calib_distortion[k];
  user.camera.set_params(p);
  return user;
}

void QuantizeImu(double gyro_lsb, double accel_lsb, std::vector<ImuSample>* imu) {
  auto q = [](double v, double lsb) { return lsb > 0.0 ? lsb * std::round(v / lsb) : v; };
  for (ImuSample& s : *imu) {
    for (int a = 0; a < 3; ++a) {
      s.gyro[a] = q(s.gyro[a], gyro_lsb);
      s.accel[a] = q(s.accel[a], accel_lsb);
    }
  }
}

std::vector<int64_t> JitterStamps(const std::vector<int64_t>& stamps, double sigma_s,
                                  uint64_t seed) {
  std::vector<int64_t> out(stamps.size());
  GaussianRng rng(seed);
  for (size_t i = 0; i < stamps.size(); ++i) {
    const double j = sigma_s * rng.Normal();
    int64_t t = stamps[i] + static_cast<int64_t>(std::llround(j * 1e9));
    if (i > 0 && t <= out[i - 1]) t = out[i - 1] + 1000;
    out[i] = t;
  }
  return out;
}

std::string RealismYaml(const RealismOptions& o, const RealismDraw& d) {
  std::ostringstream y;
  const ExposureOptions& e = o.camera.exposure;
  const MotionBlurOptions& b = o.camera.motion_blur;
  const RollingShutterOptions& rs = o.camera.rolling_shutter;
  const SensorOptions& s = o.camera.sensor;
  const OpticsOptions& op = o.camera.optics;
  const ImuRealismOptions& i = o.imu;
  const CalibrationErrorOptions& c = o.calibration;
  auto B = [](bool v) { return v ? "true" : "false"; };
  y << "# nerfvins-sim realism: the options (tools/sim/realism.h) and every value drawn\n"
    << "# for this run. Same options + seed => same file.\n"
    << "preset: " << o.preset << "\n"
    << "seed: " << d.seed << "\n"
    << "options:\n"
    << "  camera:\n"
    << "    exposure: {auto: " << B(e.auto_exposure) << ", exposure_ms: " << G17(e.exposure_ms)
    << ", gain: " << G17(e.gain) << ", min_exposure_ms: " << G17(e.min_exposure_ms)
    << ", max_exposure_ms: " << G17(e.max_exposure_ms) << ", min_gain: " << G17(e.min_gain)
    << ", max_gain: " << G17(e.max_gain) << ", target_mean: " << G17(e.target_mean)
    << ", ae_rate: " << G17(e.ae_rate) << ", ae_latency_frames: " << e.ae_latency_frames
    << ", ae_preroll: " << B(e.ae_preroll)
    << ", saturation_exposure_ms: " << G17(e.saturation_exposure_ms) << "}\n"
    << "    motion_blur: {enabled: " << B(b.enabled) << ", max_step_px: " << G17(b.max_step_px)
    << ", max_samples: " << b.max_samples << "}\n"
    << "    rolling_shutter: {readout_ms: " << G17(rs.readout_ms) << ", min_bands: " << rs.min_bands
    << "}\n"
    << "    sensor: {noise: " << B(s.noise) << ", full_well_e: " << G17(s.full_well_e)
    << ", adc_bits: " << s.adc_bits << ", read_noise_dn: " << G17(s.read_noise_dn)
    << ", prnu: " << G17(s.prnu) << "}\n"
    << "    optics: {vignetting: " << G17(op.vignetting)
    << ", white_balance_sigma: " << G17(op.white_balance_sigma) << ", srgb: " << B(op.srgb)
    << ", jpeg_quality: " << op.jpeg_quality << "}\n"
    << "  imu: {gyro_bias_sigma: " << G17(i.gyro_bias_sigma)
    << ", accel_bias_sigma: " << G17(i.accel_bias_sigma) << ", scale_sigma: " << G17(i.scale_sigma)
    << ", misalignment_sigma_deg: " << G17(i.misalignment_sigma_deg)
    << ", gyro_lsb: " << G17(i.gyro_lsb) << ", accel_lsb: " << G17(i.accel_lsb)
    << ", imu_jitter_us: " << G17(i.imu_jitter_us) << ", cam_jitter_us: " << G17(i.cam_jitter_us)
    << ", noise_factor: " << G17(i.noise_factor) << "}\n"
    << "  calibration: {rotation_deg: " << G17(c.rotation_deg)
    << ", translation_m: " << G17(c.translation_m) << ", time_offset_s: " << G17(c.time_offset_s)
    << ", focal_rel: " << G17(c.focal_rel) << ", principal_point_px: " << G17(c.principal_point_px)
    << ", distortion_rel: " << G17(c.distortion_rel) << "}\n"
    << "drawn:\n"
    << "  imu:\n"
    << "    # measured = M true + bias + noise; M = I + diag(scale) + misalignment\n"
    << "    gyro_turn_on_bias: " << Vec(d.gyro_bias) << "  # rad/s\n"
    << "    accel_turn_on_bias: " << Vec(d.accel_bias) << "  # m/s^2\n"
    << "    gyro_scale: " << Vec(d.gyro_scale) << "\n"
    << "    accel_scale: " << Vec(d.accel_scale) << "\n"
    << "    gyro_misalignment_rad:" << Matrix(d.gyro_misalignment, "      ") << "\n"
    << "    accel_misalignment_rad:" << Matrix(d.accel_misalignment, "      ") << "\n"
    << "    gyro_matrix:" << Matrix(d.GyroMatrix(), "      ") << "\n"
    << "    accel_matrix:" << Matrix(d.AccelMatrix(), "      ") << "\n"
    << "  calibration:\n"
    << "    # user T_cam_imu = (Exp(rotation) R_cam_imu, p_cam_imu + translation)\n"
    << "    rotation_rad: " << Vec(d.calib_rotation) << "\n"
    << "    rotation_deg_norm: " << G17(d.calib_rotation.norm() / kDeg) << "\n"
    << "    translation_m: " << Vec(d.calib_translation) << "\n"
    << "    translation_m_norm: " << G17(d.calib_translation.norm()) << "\n"
    << "    time_offset_s: " << G17(d.calib_time_offset_s) << "\n"
    << "    focal_rel: " << Vec(d.calib_focal) << "  # fx, fy times (1 + focal_rel)\n"
    << "    principal_point_px: " << Vec(d.calib_principal_point) << "\n"
    << "    distortion_rel: " << Vec(d.calib_distortion) << "  # each coefficient times (1 + .)\n"
    << "  camera:\n"
    << "    white_balance_rgb: " << Vec(d.white_balance) << "\n"
    << "    prnu_seed: " << d.prnu_seed << "\n"
    << "    frame_noise_seed: " << d.frame_noise_seed << "\n"
    << "    imu_jitter_seed: " << d.imu_jitter_seed << "\n"
    << "    cam_jitter_seed: " << d.cam_jitter_seed << "\n";
  return y.str();
}

}  // namespace nerfvins::sim
