#include "server/estimator/propagator.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

ImuState Boxplus(const ImuState& x, const VectorXd& d) {
  ImuState y = x;
  y.R_world_imu = x.R_world_imu * ExpSO3(d.segment<3>(0));
  y.p_world_imu += d.segment<3>(3);
  y.v_world_imu += d.segment<3>(6);
  y.bias_gyro += d.segment<3>(9);
  y.bias_accel += d.segment<3>(12);
  return y;
}

VectorXd Boxminus(const ImuState& a, const ImuState& b) {  // a - b
  VectorXd d(15);
  d.segment<3>(0) = LogSO3(b.R_world_imu.transpose() * a.R_world_imu);
  d.segment<3>(3) = a.p_world_imu - b.p_world_imu;
  d.segment<3>(6) = a.v_world_imu - b.v_world_imu;
  d.segment<3>(9) = a.bias_gyro - b.bias_gyro;
  d.segment<3>(12) = a.bias_accel - b.bias_accel;
  return d;
}

// Smoothly varying, strongly rotating IMU data over [0, duration] at rate_hz.
std::vector<ImuKnot> MakeKnots(double duration, double rate_hz) {
  std::vector<ImuKnot> knots;
  const int n = static_cast<int>(duration * rate_hz);
  for (int i = 0; i <= n; ++i) {
    const double t = i / rate_hz;
    ImuKnot k;
    k.t = t;
    k.gyro = Vec3(1.2 * std::sin(3.0 * t) + 0.3, -0.8 * std::cos(2.0 * t),
                  0.5 + 0.7 * std::sin(5.0 * t));
    k.accel = Vec3(0.5 * std::cos(4.0 * t), 9.0 + std::sin(2.0 * t), 2.0 * std::sin(3.0 * t));
    knots.push_back(k);
  }
  return knots;
}

ImuState MakeState() {
  ImuState x;
  x.R_world_imu = ExpSO3(Vec3(0.3, -0.5, 1.1));
  x.p_world_imu = Vec3(1.0, -2.0, 0.5);
  x.v_world_imu = Vec3(0.4, 0.2, -0.3);
  x.bias_gyro = Vec3(0.01, -0.02, 0.015);
  x.bias_accel = Vec3(0.05, -0.03, 0.08);
  return x;
}

TEST(PropagatorTest, PhiMatchesNumericalDerivativeOfRk4Mean) {
  const auto knots = MakeKnots(0.25, 200.0);
  const ImuState x = MakeState();
  ImuNoise noise;
  const Propagation prop = PropagateWithCovariance(x, nullptr, knots, noise);
  // The mean of the covariance propagation equals the mean-only propagation.
  const ImuState y = PropagateMean(x, knots);
  EXPECT_MATRIX_NEAR(Boxminus(prop.x, y), VectorXd::Zero(15), 1e-12);

  auto f = [&](const VectorXd& d) { return Boxminus(PropagateMean(Boxplus(x, d), knots), y); };
  const MatrixXd Jnum = testkit::NumericalJacobian(f, VectorXd::Zero(15), 1e-6);
  EXPECT_MATRIX_NEAR(prop.Phi, Jnum, 1e-7);
  // Not trivially identity.
  EXPECT_GT((prop.Phi - Mat15::Identity()).norm(), 0.1);
}

TEST(PropagatorTest, Rk4StepBiasJacobiansMatchNumerical) {
  const Vec3 w0(0.9, -1.5, 2.0), w1(1.3, -1.1, 2.4), a0(0.3, 9.5, -1.0), a1(0.8, 9.1, -0.4);
  const double h = 0.02;  // a long step so the stage structure matters
  const Rk4Step s = ComputeRk4Step(w0, w1, a0, a1, h, true);
  auto f = [&](const VectorXd& b) {
    const Vec3 bg = b.head<3>(), ba = b.tail<3>();
    const Rk4Step t = ComputeRk4Step(w0 - bg, w1 - bg, a0 - ba, a1 - ba, h, false);
    VectorXd out(9);
    out.segment<3>(0) = LogSO3(s.dR.transpose() * t.dR);
    out.segment<3>(3) = t.dv;
    out.segment<3>(6) = t.dp;
    return out;
  };
  const MatrixXd J = testkit::NumericalJacobian(f, VectorXd::Zero(6), 1e-6);
  EXPECT_MATRIX_NEAR(J.block(0, 0, 3, 3), s.dR_dbg, 1e-9);
  EXPECT_MATRIX_NEAR(J.block(0, 3, 3, 3), Mat3::Zero(), 1e-9);
  EXPECT_MATRIX_NEAR(J.block(3, 0, 3, 3), s.dv_dbg, 1e-9);
  EXPECT_MATRIX_NEAR(J.block(3, 3, 3, 3), s.dv_dba, 1e-9);
  EXPECT_MATRIX_NEAR(J.block(6, 0, 3, 3), s.dp_dbg, 1e-9);
  EXPECT_MATRIX_NEAR(J.block(6, 3, 3, 3), s.dp_dba, 1e-9);
}

TEST(PropagatorTest, MeanMatchesAnalyticMotion) {
  // Constant body rate w and constant world acceleration a_w:
  // R(t) = R0 Exp(w t), v(t) = v0 + a_w t, p(t) = p0 + v0 t + a_w t^2 / 2,
  // specific force a_m(t) = R(t)^T (a_w - g). The rotation is exact for any
  // rate; v and p carry the error of interpolating the rotating a_m linearly
  // between samples, O(h^2) (|w|^2 h^2 |a_m| / 12 per unit time), so halving
  // the step must cut it by about 4.
  const Vec3 w(0.4, -0.9, 0.7), a_w(0.3, -0.2, 0.5), g(0, 0, -kGravity);
  ImuState x = MakeState();
  x.bias_gyro.setZero();
  x.bias_accel.setZero();
  const double T = 2.0;
  auto run = [&](double rate, double* err_v, double* err_p) {
    std::vector<ImuKnot> knots;
    for (int i = 0; i <= static_cast<int>(T * rate); ++i) {
      const double t = i / rate;
      ImuKnot k;
      k.t = t;
      k.gyro = w;
      k.accel = (x.R_world_imu * ExpSO3(w * t)).transpose() * (a_w - g);
      knots.push_back(k);
    }
    const ImuState y = PropagateMean(x, knots);
    EXPECT_LT(AngularDistance(Quat(y.R_world_imu), Quat(x.R_world_imu * ExpSO3(w * T))), 1e-9);
    *err_v = (y.v_world_imu - (x.v_world_imu + a_w * T)).norm();
    *err_p = (y.p_world_imu - (x.p_world_imu + x.v_world_imu * T + 0.5 * a_w * T * T)).norm();
  };
  double ev400, ep400, ev800, ep800;
  run(400.0, &ev400, &ep400);
  run(800.0, &ev800, &ep800);
  EXPECT_LT(ev400, 2e-5);
  EXPECT_LT(ep400, 2e-5);
  EXPECT_NEAR(ev400 / ev800, 4.0, 0.2);
  EXPECT_NEAR(ep400 / ep800, 4.0, 0.2);
}

TEST(PropagatorTest, FejPhiKeepsYawAndPositionUnobservable) {
  const auto knots = MakeKnots(0.1, 200.0);
  const ImuState x = MakeState();
  ImuState x_fej = Boxplus(
      x, (VectorXd(15) << 0.01, -0.02, 0.03, 0.05, 0.02, -0.04, 0.01, 0.02, -0.03, 0, 0, 0, 0, 0, 0)
             .finished());
  const Propagation prop = PropagateWithCovariance(x, &x_fej, knots, ImuNoise{});
  // Nullspace N(x) = [R^T e_z; -[p]x e_z; -[v]x e_z; 0; 0] (yaw) and [0; I; 0; 0; 0].
  auto nullspace = [](const ImuState& s) {
    Eigen::Matrix<double, 15, 4> N = Eigen::Matrix<double, 15, 4>::Zero();
    const Vec3 ez(0, 0, 1);
    N.block<3, 3>(3, 0) = Mat3::Identity();
    N.block<3, 1>(0, 3) = s.R_world_imu.transpose() * ez;
    N.block<3, 1>(3, 3) = -Skew(s.p_world_imu) * ez;
    N.block<3, 1>(6, 3) = -Skew(s.v_world_imu) * ez;
    return N;
  };
  EXPECT_MATRIX_NEAR(prop.Phi * nullspace(x_fej), nullspace(prop.x), 1e-12);
}

TEST(PropagatorTest, NoiseCovarianceMatchesMonteCarlo) {
  // IMU samples with white noise of std sigma * sqrt(rate) and bias random walk;
  // the spread of the propagated state should match Q.
  ImuNoise noise;
  noise.gyro_noise_density = 2e-3;
  noise.accel_noise_density = 2e-2;
  noise.gyro_random_walk = 1e-3;
  noise.accel_random_walk = 1e-2;
  const double rate = 200.0, T = 0.5;
  const auto knots = MakeKnots(T, rate);
  const ImuState x = MakeState();
  const Propagation prop = PropagateWithCovariance(x, nullptr, knots, noise);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n01(0.0, 1.0);
  const int trials = 3000;
  MatrixXd E(15, trials);
  const double sd = std::sqrt(rate);
  for (int k = 0; k < trials; ++k) {
    // Truth: biases random-walk; the measurements carry the true bias + noise.
    // The estimate integrates the measurements with the fixed initial bias x.
    std::vector<ImuKnot> noisy = knots;
    Vec3 dbg = Vec3::Zero(), dba = Vec3::Zero();
    for (size_t i = 0; i < noisy.size(); ++i) {
      if (i > 0) {
        for (int a = 0; a < 3; ++a) {
          dbg[a] += noise.gyro_random_walk / sd * n01(rng);
          dba[a] += noise.accel_random_walk / sd * n01(rng);
        }
      }
      for (int a = 0; a < 3; ++a) {
        noisy[i].gyro[a] += dbg[a] + noise.gyro_noise_density * sd * n01(rng);
        noisy[i].accel[a] += dba[a] + noise.accel_noise_density * sd * n01(rng);
      }
    }
    // Truth: the motion of the clean data (prop.x) with the walked bias; the
    // estimate integrates the noisy data with the initial bias.
    ImuState truth = prop.x;
    truth.bias_gyro += dbg;
    truth.bias_accel += dba;
    E.col(k) = Boxminus(truth, PropagateMean(x, noisy));
  }
  const MatrixXd C = E * E.transpose() / trials;
  for (int i = 0; i < 15; ++i) {
    const double q = prop.Q(i, i);
    EXPECT_NEAR(C(i, i) / q, 1.0, 0.12) << "state index " << i << " Q " << q << " MC " << C(i, i);
  }
}

TEST(PropagatorTest, SelectKnotsInterpolatesEndsAndReportsGaps) {
  std::deque<ImuSample> buf;
  const int64_t epoch = 1'000'000'000'000;
  for (int i = 0; i < 11; ++i) {
    ImuSample s;
    s.t_ns = epoch + i * 10'000'000;  // 100 Hz
    s.gyro = Vec3(i, 0, 0);
    s.accel = Vec3(0, 2.0 * i, 0);
    buf.push_back(s);
  }
  auto knots = SelectImuKnots(buf, epoch, 0.015, 0.052, 0.0);
  ASSERT_TRUE(knots.ok()) << knots.status().ToString();
  ASSERT_EQ(knots->size(), 6u);  // 0.015, .02, .03, .04, .05, .052
  EXPECT_NEAR(knots->front().gyro.x(), 1.5, 1e-9);
  EXPECT_NEAR(knots->back().gyro.x(), 5.2, 1e-9);
  EXPECT_NEAR(knots->back().accel.y(), 10.4, 1e-9);
  auto same = SelectImuKnots(buf, epoch, 0.03, 0.03, 0.0);
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->size(), 1u);
  auto beyond = SelectImuKnots(buf, epoch, 0.05, 0.2, 0.01);
  EXPECT_EQ(beyond.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(beyond.status().message().find("0.200000"), std::string::npos)
      << beyond.status().message();
  auto backward = SelectImuKnots(buf, epoch, 0.05, 0.04, 0.0);
  EXPECT_EQ(backward.status().code(), StatusCode::kInvalidArgument);
  auto held = SelectImuKnots(buf, epoch, 0.09, 0.105, 0.01);
  ASSERT_TRUE(held.ok());
  EXPECT_NEAR(held->back().gyro.x(), 10.0, 1e-12);
}

}  // namespace
}  // namespace nerfvins::estimator
