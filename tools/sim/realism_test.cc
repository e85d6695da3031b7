// Realism options (presets, YAML overrides with key-path errors) and the
// drawn values: their sizes over many seeds, determinism, and how the
// calibration the user gets is perturbed from the truth.
#include "tools/sim/realism.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "tests/testkit/testkit.h"

namespace nerfvins::sim {
namespace {

constexpr double kDeg = M_PI / 180.0;

TEST(Realism, Presets) {
  auto clean = RealismPreset("clean");
  ASSERT_TRUE(clean.ok());
  EXPECT_FALSE(clean->enabled);
  auto d455 = RealismPreset("d455");
  ASSERT_TRUE(d455.ok());
  EXPECT_TRUE(d455->enabled);
  EXPECT_EQ(d455->camera.rolling_shutter.readout_ms, 0.0);  // global shutter
  EXPECT_EQ(d455->camera.optics.jpeg_quality, 90);
  EXPECT_EQ(d455->camera.sensor.read_noise_dn, 1.5);
  EXPECT_EQ(d455->camera.sensor.prnu, 0.005);
  EXPECT_EQ(d455->camera.optics.vignetting, 0.3);
  EXPECT_EQ(d455->imu.noise_factor, 1.3);
  EXPECT_NEAR(d455->imu.gyro_lsb, 0.1 * kDeg, 1e-15);
  auto phone = RealismPreset("phone");
  ASSERT_TRUE(phone.ok());
  EXPECT_EQ(phone->camera.rolling_shutter.readout_ms, 25.0);
  EXPECT_GE(phone->camera.rolling_shutter.min_bands, 16);
  EXPECT_TRUE(phone->Validate().ok());
  EXPECT_TRUE(d455->Validate().ok());
  auto bad = RealismPreset("gopro");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("clean | d455 | phone"), std::string::npos);
}

TEST(Realism, YamlOverridesAndKeyPathErrors) {
  RealismOptions o = *RealismPreset("d455");
  ASSERT_TRUE(ApplyRealismYaml("camera:\n  exposure: {max_gain: 4, auto: false}\n"
                               "  rolling_shutter: {readout_ms: 10}\n"
                               "imu: {noise_factor: 2.0}\ncalibration: {rotation_deg: 1.0}\n",
                               "cfg.yaml", &o)
                  .ok());
  EXPECT_EQ(o.camera.exposure.max_gain, 4.0);
  EXPECT_FALSE(o.camera.exposure.auto_exposure);
  EXPECT_EQ(o.camera.rolling_shutter.readout_ms, 10.0);
  EXPECT_EQ(o.imu.noise_factor, 2.0);
  EXPECT_EQ(o.calibration.rotation_deg, 1.0);
  EXPECT_EQ(o.camera.sensor.full_well_e, 9000.0);  // untouched
  struct Case {
    std::string yaml, expect;
  };
  const Case cases[] = {
      {"camera:\n  exposure: {max_gian: 4}\n", "camera.exposure.max_gian"},
      {"camera:\n  sensr: {}\n", "camera.sensr"},
      {"imu: {noise_factor: lots}\n", "imu.noise_factor: expected a number"},
      {"calibrations: {}\n", "calibrations"},
      {"camera:\n  exposure: {min_gain: 2, max_gain: 1}\n", "camera.exposure.max_gain must be in"},
      {"camera:\n  optics: {jpeg_quality: 101}\n",
       "camera.optics.jpeg_quality must be in [0, 100]"},
      {"imu: {noise_factor: 0.5}\n", "imu.noise_factor must be in [1, 100]"},
  };
  for (const Case& c : cases) {
    RealismOptions x = *RealismPreset("d455");
    const Status st = ApplyRealismYaml(c.yaml, "cfg.yaml", &x);
    ASSERT_FALSE(st.ok()) << c.yaml;
    EXPECT_NE(st.message().find(c.expect), std::string::npos) << st.message();
    EXPECT_NE(st.message().find("cfg.yaml"), std::string::npos) << st.message();
    EXPECT_EQ(x.camera.exposure.max_gain, 8.0);  // unchanged on error
  }
  const std::string dir = testkit::MakeTempDir("realism_yaml");
  std::ofstream(dir + "/r.yaml") << "camera:\n  motion_blur: {max_step_px: 0.5}\n";
  RealismOptions f = *RealismPreset("d455");
  ASSERT_TRUE(ApplyRealismYamlFile(dir + "/r.yaml", &f).ok());
  EXPECT_EQ(f.camera.motion_blur.max_step_px, 0.5);
  EXPECT_EQ(ApplyRealismYamlFile(dir + "/missing.yaml", &f).code(), StatusCode::kNotFound);
}

/// RMS of the norm of each of `n` draws.
template <typename F>
double Rms(int n, F value) {
  double s = 0.0;
  for (int i = 0; i < n; ++i) {
    const double v = value(i);
    s += v * v;
  }
  return std::sqrt(s / n);
}

TEST(Realism, DrawnValuesHaveTheirStatedSizeOverManySeeds) {
  const RealismOptions o = *RealismPreset("d455");
  const int n = 4000;
  std::vector<RealismDraw> d;
  for (int i = 0; i < n; ++i) d.push_back(DrawRealism(o, 1000 + i));
  // Each is the RMS (norm) or std (per component) of a zero-mean Gaussian;
  // with 4000 seeds (x 2-6 components) the estimate is good to ~1.5 %.
  const double tol = 0.04;
  auto near = [&](double got, double want, const char* what) {
    EXPECT_NEAR(got / want, 1.0, tol) << what << ": " << got << " vs " << want;
  };
  near(Rms(n, [&](int i) { return d[i].calib_rotation.norm(); }), 0.3 * kDeg, "T_cam_imu rotation");
  near(Rms(n, [&](int i) { return d[i].calib_translation.norm(); }), 0.003,
       "T_cam_imu translation");
  near(Rms(n, [&](int i) { return d[i].calib_time_offset_s; }), 0.002, "time offset");
  near(Rms(n, [&](int i) { return d[i].calib_focal.norm(); }) / std::sqrt(2.0), 0.003, "focal");
  near(Rms(n, [&](int i) { return d[i].calib_principal_point.norm(); }) / std::sqrt(2.0), 0.5,
       "principal point");
  near(Rms(n, [&](int i) { return d[i].calib_distortion.norm(); }) / 2.0, 0.05, "distortion");
  near(Rms(n, [&](int i) { return d[i].gyro_bias.norm(); }) / std::sqrt(3.0), 0.003, "gyro bias");
  near(Rms(n, [&](int i) { return d[i].accel_bias.norm(); }) / std::sqrt(3.0), 0.05, "accel bias");
  near(Rms(n, [&](int i) { return d[i].gyro_scale.norm(); }) / std::sqrt(3.0), 0.003, "gyro scale");
  near(Rms(n, [&](int i) { return d[i].accel_scale.norm(); }) / std::sqrt(3.0), 0.003,
       "accel scale");
  near(Rms(n, [&](int i) { return d[i].gyro_misalignment.norm(); }) / std::sqrt(6.0), 0.1 * kDeg,
       "gyro misalignment");
  near(Rms(n, [&](int i) { return d[i].accel_misalignment.norm(); }) / std::sqrt(6.0), 0.1 * kDeg,
       "accel misalignment");
  near(Rms(n, [&](int i) { return d[i].white_balance.x() - 1.0; }), 0.03, "white balance R");
  // Zero mean (|mean| < 3 std / sqrt(n)).
  double mean_t = 0.0;
  for (const RealismDraw& x : d) mean_t += x.calib_time_offset_s / n;
  EXPECT_LT(std::abs(mean_t), 3 * 0.002 / std::sqrt(n));
  for (const RealismDraw& x : d) {
    EXPECT_EQ(x.gyro_misalignment.diagonal().norm(), 0.0);
    EXPECT_EQ(x.white_balance.y(), 1.0);
  }
  // Sizes 0 draw zeros.
  RealismOptions zero = o;
  zero.calibration = CalibrationErrorOptions{0, 0, 0, 0, 0, 0};
  zero.imu.gyro_bias_sigma = 0.0;
  const RealismDraw z = DrawRealism(zero, 5);
  EXPECT_EQ(z.calib_rotation.norm() + z.calib_translation.norm() + z.gyro_bias.norm(), 0.0);
}

TEST(Realism, SameSeedSameDraw) {
  const RealismOptions o = *RealismPreset("d455");
  const RealismDraw a = DrawRealism(o, 42), b = DrawRealism(o, 42), c = DrawRealism(o, 43);
  EXPECT_EQ(RealismYaml(o, a), RealismYaml(o, b));
  EXPECT_NE(RealismYaml(o, a), RealismYaml(o, c));
  EXPECT_EQ(a.gyro_bias, b.gyro_bias);
  EXPECT_NE(a.gyro_bias, c.gyro_bias);
  EXPECT_NE(a.frame_noise_seed, c.frame_noise_seed);
}

TEST(Realism, PerturbedCalibrationIsTheTruthMovedByTheDraw) {
  CameraCalibration truth;
  truth.camera = *Camera::Create(424, 240, 208.4, 207.5, 210.5, 118.9, DistortionModel::kRadtan,
                                 Vec4(-0.0457, 0.0342, -0.0004, 0.0004));
  truth.T_imu_cam = SE3d(ExpQuat(Vec3(0.01, -0.02, 0.005)), Vec3(0.027, 0.003, 0.023));
  truth.time_offset_s = 0.0025;
  const RealismDraw d = DrawRealism(*RealismPreset("d455"), 7);
  const CameraCalibration user = PerturbCalibration(truth, d);
  const SE3d T_true = truth.T_imu_cam.inverse(), T_user = user.T_imu_cam.inverse();  // T_cam_imu
  EXPECT_NEAR(LogQuat(T_user.q() * T_true.q().conjugate()).norm(), d.calib_rotation.norm(), 1e-12);
  EXPECT_MATRIX_NEAR(LogQuat(T_user.q() * T_true.q().conjugate()), d.calib_rotation, 1e-12);
  EXPECT_MATRIX_NEAR(T_user.p() - T_true.p(), d.calib_translation, 1e-12);
  EXPECT_NEAR(user.time_offset_s - truth.time_offset_s, d.calib_time_offset_s, 1e-15);
  EXPECT_NEAR(user.camera.fx() / truth.camera.fx() - 1.0, d.calib_focal[0], 1e-12);
  EXPECT_NEAR(user.camera.fy() / truth.camera.fy() - 1.0, d.calib_focal[1], 1e-12);
  EXPECT_NEAR(user.camera.cx() - truth.camera.cx(), d.calib_principal_point[0], 1e-12);
  EXPECT_NEAR(user.camera.cy() - truth.camera.cy(), d.calib_principal_point[1], 1e-12);
  for (int k = 0; k < 4; ++k)
    EXPECT_NEAR(user.camera.distortion()[k] / truth.camera.distortion()[k] - 1.0,
                d.calib_distortion[k], 1e-12);
  EXPECT_EQ(user.camera.width(), 424);
}

TEST(Realism, ImuQuantizationAndStampJitter) {
  std::vector<ImuSample> imu(1000);
  for (size_t i = 0; i < imu.size(); ++i) {
    imu[i].gyro = Vec3(0.1234567 * i, -0.00087 * i, 1.0 / (i + 1));
    imu[i].accel = Vec3(9.81, -0.0123 * i, 0.5 / (i + 1));
  }
  const double g = 0.1 * kDeg, a = 0.00980665;
  std::vector<ImuSample> q = imu;
  QuantizeImu(g, a, &q);
  for (size_t i = 0; i < q.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(q[i].gyro[k] / g, std::round(q[i].gyro[k] / g), 1e-9);
      EXPECT_NEAR(q[i].accel[k] / a, std::round(q[i].accel[k] / a), 1e-9);
      EXPECT_LE(std::abs(q[i].gyro[k] - imu[i].gyro[k]), 0.5 * g + 1e-15);
      EXPECT_LE(std::abs(q[i].accel[k] - imu[i].accel[k]), 0.5 * a + 1e-15);
    }
  }
  std::vector<int64_t> t(20000);
  for (size_t i = 0; i < t.size(); ++i) t[i] = 1000000000ll + 2500000ll * i;  // 400 Hz
  const std::vector<int64_t> j = JitterStamps(t, 20e-6, 3);
  double s2 = 0.0;
  for (size_t i = 0; i < t.size(); ++i) {
    s2 += std::pow((j[i] - t[i]) * 1e-9, 2);
    if (i > 0) {
      EXPECT_GT(j[i], j[i - 1]);
    }
  }
  EXPECT_NEAR(std::sqrt(s2 / t.size()) / 20e-6, 1.0, 0.03);
  EXPECT_EQ(JitterStamps(t, 20e-6, 3), j);
  // A jitter larger than the spacing still keeps the stamps increasing.
  const std::vector<int64_t> big = JitterStamps(t, 0.01, 3);
  for (size_t i = 1; i < big.size(); ++i) EXPECT_GT(big[i], big[i - 1]);
}

}  // namespace
}  // namespace nerfvins::sim
