#include "tools/sim/imu_synth.h"

#include <gtest/gtest.h>

#include <cmath>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::sim {
namespace {

struct NavState {
  Quat q = Quat::Identity();  // R_world_imu
  Vec3 p = Vec3::Zero();
  Vec3 v = Vec3::Zero();
};

struct NavDerivative {
  Quat dq;  // quaternion coefficients' derivative
  Vec3 dp, dv;
};

NavDerivative Derivative(const NavState& x, const Vec3& omega, const Vec3& f) {
  NavDerivative d;
  const Quat w(0.0, 0.5 * omega.x(), 0.5 * omega.y(), 0.5 * omega.z());
  d.dq.coeffs() = (x.q * w).coeffs();  // dq/dt = 1/2 q (x) (0, omega)
  d.dp = x.v;
  d.dv = x.q * f + GravityWorld();
  return d;
}

NavState Add(const NavState& x, const NavDerivative& d, double h) {
  NavState y;
  y.q.coeffs() = x.q.coeffs() + h * d.dq.coeffs();
  y.p = x.p + h * d.dp;
  y.v = x.v + h * d.dv;
  return y;
}

// Classic RK4 over one IMU interval with the measurements interpolated
// linearly between the two samples (biases removed).
NavState Rk4Step(const NavState& x, const Vec3& w0, const Vec3& w1, const Vec3& f0, const Vec3& f1,
                 double dt) {
  const Vec3 wm = 0.5 * (w0 + w1), fm = 0.5 * (f0 + f1);
  const NavDerivative k1 = Derivative(x, w0, f0);
  const NavDerivative k2 = Derivative(Add(x, k1, 0.5 * dt), wm, fm);
  const NavDerivative k3 = Derivative(Add(x, k2, 0.5 * dt), wm, fm);
  const NavDerivative k4 = Derivative(Add(x, k3, dt), w1, f1);
  NavState y;
  y.q.coeffs() =
      x.q.coeffs() +
      dt / 6.0 * (k1.dq.coeffs() + 2 * k2.dq.coeffs() + 2 * k3.dq.coeffs() + k4.dq.coeffs());
  y.q.normalize();
  y.p = x.p + dt / 6.0 * (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp);
  y.v = x.v + dt / 6.0 * (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv);
  return y;
}

Result<SE3Spline> ArTableSpline(const std::string& path) {
  NV_ASSIGN_OR_RETURN(std::vector<StampedPose> poses, ReadTumTrajectory(path));
  const double t0 = poses.front().t_s;
  for (auto& p : poses) p.t_s -= t0;
  return SE3Spline::Fit(poses);
}

TEST(ImuSynth, NoiseFreeRk4IntegrationFollowsGroundTruthFor10s) {
  NV_REQUIRE_SHARED(path, "data/trajectories/ar_table_01.txt");
  auto spline = ArTableSpline(path);
  ASSERT_TRUE(spline.ok()) << spline.status().ToString();
  ImuSynthOptions o;
  o.rate_hz = 400.0;
  o.add_white_noise = false;
  o.add_bias_walk = false;
  o.initial_bias_gyro = Vec3(0.01, -0.02, 0.005);
  o.initial_bias_accel = Vec3(-0.1, 0.05, 0.2);
  const int64_t origin = 1'000'000'000'000;
  // 10 s of the most dynamic part of the trajectory (20 s .. 30 s).
  auto out = SynthesizeImu(*spline, origin, 20'000'000'000, 30'000'000'000, o);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  ASSERT_EQ(out->imu.size(), 4001u);
  const auto& gt = out->groundtruth;
  NavState x;
  x.q = gt.front().T_world_imu.q();
  x.p = gt.front().T_world_imu.p();
  x.v = gt.front().v_world_imu;
  double max_dp = 0.0, max_dq_deg = 0.0;
  for (size_t k = 0; k + 1 < out->imu.size(); ++k) {
    const ImuSample& a = out->imu[k];
    const ImuSample& b = out->imu[k + 1];
    const double dt = NsToSec(b.t_ns - a.t_ns);
    x = Rk4Step(x, a.gyro - gt[k].bias_gyro, b.gyro - gt[k + 1].bias_gyro,
                a.accel - gt[k].bias_accel, b.accel - gt[k + 1].bias_accel, dt);
    max_dp = std::max(max_dp, (x.p - gt[k + 1].T_world_imu.p()).norm());
    max_dq_deg = std::max(max_dq_deg, AngularDistance(x.q, gt[k + 1].T_world_imu.q()) * 180 / M_PI);
  }
  std::printf("RK4 over 10 s at 400 Hz: max position error %.3f mm, max rotation error %.5f deg\n",
              max_dp * 1e3, max_dq_deg);
  EXPECT_LT(max_dp, 5e-3);
  EXPECT_LT(max_dq_deg, 0.05);
}

TEST(ImuSynth, NoiseHasTheConfiguredStatistics) {
  // A static body: the measurement minus truth is exactly noise + bias.
  const Quat q = ExpQuat(Vec3(0.2, 0.1, -0.4));
  auto spline = SE3Spline::Create(0.0, 1.0, std::vector<Quat>(400, q),
                                  std::vector<Vec3>(400, Vec3(0.5, 0.0, 1.2)));
  ASSERT_TRUE(spline.ok());
  ImuSynthOptions o;
  o.rate_hz = 400.0;
  o.noise.gyro_noise_density = 2.0544166e-4;
  o.noise.gyro_random_walk = 1.110622e-5;
  o.noise.accel_noise_density = 2.07649074e-3;
  o.noise.accel_random_walk = 4.1327852e-4;
  o.seed = 1234;
  auto out = SynthesizeImu(*spline, 0, 0, 250'000'000'000, o);  // 250 s, 100001 samples
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  const size_t n = out->imu.size();
  ASSERT_EQ(n, 100001u);
  const Vec3 f_true = q.conjugate() * Vec3(0, 0, 9.81);
  const double sg = o.noise.gyro_noise_density * std::sqrt(o.rate_hz);
  const double sa = o.noise.accel_noise_density * std::sqrt(o.rate_hz);
  const double wg = o.noise.gyro_random_walk * std::sqrt(1.0 / o.rate_hz);
  const double wa = o.noise.accel_random_walk * std::sqrt(1.0 / o.rate_hz);
  Vec3 sum_g = Vec3::Zero(), sum_a = Vec3::Zero(), sq_g = Vec3::Zero(), sq_a = Vec3::Zero();
  Vec3 lag_g = Vec3::Zero();
  Vec3 sq_wg = Vec3::Zero(), sq_wa = Vec3::Zero();
  Vec3 prev_ng = Vec3::Zero();
  for (size_t k = 0; k < n; ++k) {
    const auto& gt = out->groundtruth[k];
    const Vec3 ng = out->imu[k].gyro - gt.bias_gyro;
    const Vec3 na = out->imu[k].accel - f_true - gt.bias_accel;
    sum_g += ng;
    sum_a += na;
    sq_g += ng.cwiseProduct(ng);
    sq_a += na.cwiseProduct(na);
    if (k > 0) {
      lag_g += ng.cwiseProduct(prev_ng);
      const Vec3 dbg = gt.bias_gyro - out->groundtruth[k - 1].bias_gyro;
      const Vec3 dba = gt.bias_accel - out->groundtruth[k - 1].bias_accel;
      sq_wg += dbg.cwiseProduct(dbg);
      sq_wa += dba.cwiseProduct(dba);
    }
    prev_ng = ng;
  }
  const double N = static_cast<double>(n);
  for (int i = 0; i < 3; ++i) {
    const double std_g = std::sqrt(sq_g[i] / N - std::pow(sum_g[i] / N, 2));
    const double std_a = std::sqrt(sq_a[i] / N - std::pow(sum_a[i] / N, 2));
    EXPECT_NEAR(std_g / sg, 1.0, 0.02) << "gyro axis " << i;
    EXPECT_NEAR(std_a / sa, 1.0, 0.02) << "accel axis " << i;
    EXPECT_LT(std::abs(sum_g[i] / N), 5 * sg / std::sqrt(N)) << "gyro mean, axis " << i;
    EXPECT_LT(std::abs(sum_a[i] / N), 5 * sa / std::sqrt(N)) << "accel mean, axis " << i;
    EXPECT_LT(std::abs(lag_g[i] / (N - 1)) / (sg * sg), 0.02) << "gyro lag-1 correlation";
    EXPECT_NEAR(std::sqrt(sq_wg[i] / (N - 1)) / wg, 1.0, 0.02) << "gyro walk axis " << i;
    EXPECT_NEAR(std::sqrt(sq_wa[i] / (N - 1)) / wa, 1.0, 0.02) << "accel walk axis " << i;
  }
  // The first sample carries the initial bias (zero), the walk starts after it.
  EXPECT_MATRIX_NEAR(out->groundtruth.front().bias_gyro, Vec3::Zero(), 0.0);
}

TEST(ImuSynth, SameSeedSameSamplesOtherSeedOthers) {
  auto spline = SE3Spline::Create(0.0, 0.5, std::vector<Quat>(10, Quat::Identity()),
                                  std::vector<Vec3>(10, Vec3::Zero()));
  ASSERT_TRUE(spline.ok());
  ImuSynthOptions o;
  o.noise.gyro_noise_density = 1e-3;
  o.noise.accel_noise_density = 1e-2;
  o.noise.gyro_random_walk = 1e-4;
  o.noise.accel_random_walk = 1e-3;
  auto a = SynthesizeImu(*spline, 0, 0, 1'000'000'000, o);
  auto b = SynthesizeImu(*spline, 0, 0, 1'000'000'000, o);
  o.seed = 2;
  auto c = SynthesizeImu(*spline, 0, 0, 1'000'000'000, o);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  ASSERT_EQ(a->imu.size(), 401u);
  bool any_diff = false;
  for (size_t k = 0; k < a->imu.size(); ++k) {
    EXPECT_EQ(a->imu[k].t_ns, b->imu[k].t_ns);
    EXPECT_EQ(a->imu[k].gyro, b->imu[k].gyro);
    EXPECT_EQ(a->imu[k].accel, b->imu[k].accel);
    any_diff = any_diff || a->imu[k].gyro != c->imu[k].gyro;
  }
  EXPECT_TRUE(any_diff);
}

TEST(ImuSynth, StampsStayInsideTheSplineAndTheCrop) {
  auto spline = SE3Spline::Create(0.0, 0.1, std::vector<Quat>(13, Quat::Identity()),
                                  std::vector<Vec3>(13, Vec3::Zero()));  // valid on [0, 1]
  ASSERT_TRUE(spline.ok());
  ImuSynthOptions o;
  o.rate_hz = 300.0;  // period 3.333.. ms: stamps rounded per sample, no drift
  auto out = SynthesizeImu(*spline, 5'000'000'000, 250'000'000, 2'000'000'000, o);
  ASSERT_TRUE(out.ok());
  EXPECT_EQ(out->imu.front().t_ns, 5'250'000'000);
  EXPECT_EQ(out->imu.size(), 226u);  // 0.25 s .. 1.0 s at 300 Hz
  EXPECT_LE(out->imu.back().t_ns, 6'000'000'000);
  for (size_t k = 1; k < out->imu.size(); ++k) {
    const int64_t d = out->imu[k].t_ns - out->imu[k - 1].t_ns;
    EXPECT_TRUE(d == 3'333'333 || d == 3'333'334) << d;
  }
  auto none = SynthesizeImu(*spline, 0, 2'000'000'000, 3'000'000'000, o);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kOutOfRange);
}

TEST(ImuSynth, ValidateNamesTheField) {
  ImuSynthOptions o;
  o.rate_hz = -1;
  Status s = o.Validate();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("imu.rate_hz"), std::string::npos);
  o.rate_hz = 400;
  o.noise.accel_random_walk = -1e-3;
  s = o.Validate();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("accelerometer_random_walk"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::sim
