// GroundTruthInitialState (the --init gt state of nerfvins-run, the stream
// client and the load test) and InitialStateCovariance (its tilt block).
#include "server/sensor/initial_state.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

namespace nerfvins {
namespace {

std::vector<GroundTruthState> Samples(const std::vector<int64_t>& stamps) {
  std::vector<GroundTruthState> gt;
  for (int64_t t : stamps) {
    GroundTruthState g;
    g.t_ns = t;
    g.T_world_imu = SE3d::Translation(Vec3(static_cast<double>(t), 0, 0));
    g.v_world_imu = Vec3(1, 2, 3);
    gt.push_back(g);
  }
  return gt;
}

TEST(GroundTruthInitialStateTest, TheLastSampleAtOrBeforeTheFirstImageElseTheFirst) {
  const std::vector<GroundTruthState> gt = Samples({100, 200, 300});
  EXPECT_EQ(GroundTruthInitialState(gt, 250).value().t_ns, 200);
  EXPECT_EQ(GroundTruthInitialState(gt, 200).value().t_ns, 200) << "at: that sample";
  EXPECT_EQ(GroundTruthInitialState(gt, 999).value().t_ns, 300);
  EXPECT_EQ(GroundTruthInitialState(gt, 50).value().t_ns, 100) << "before all: the first";
  const GroundTruthState g = GroundTruthInitialState(gt, 250).value();
  EXPECT_EQ(g.T_world_imu.p().x(), 200.0);
  EXPECT_EQ(g.v_world_imu, Vec3(1, 2, 3));
  const Result<GroundTruthState> none = GroundTruthInitialState({}, 0);
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
}

TEST(InitialStateCovarianceTest, DiagonalBlocksAndTheTiltBlockInTheImuFrame) {
  InitialStateSigmas s;
  s.tilt_rad = 0.02;
  s.yaw_rad = 0.1;
  s.position_m = 0.3;
  s.velocity_mps = 0.04;
  s.gyro_bias_radps = 0.005;
  s.accel_bias_mps2 = 0.2;
  const Mat3 R = ExpSO3(Vec3(0.4, -0.7, 1.1));
  const InitialStateCovarianceMatrix P = InitialStateCovariance(R, s);
  EXPECT_NEAR((P - P.transpose()).norm(), 0.0, 1e-18);
  const double v[4] = {0.3, 0.04, 0.005, 0.2};
  for (int b = 0; b < 4; ++b) {
    for (int i = 0; i < 3; ++i) {
      const int k = 3 + 3 * b + i;
      EXPECT_DOUBLE_EQ(P(k, k), v[b] * v[b]) << k;
      EXPECT_EQ(P.row(k).cwiseAbs().sum(), P(k, k)) << "diagonal outside the orientation";
    }
  }
  // The IMU-frame error dtheta of R Exp(dtheta) is R^T phi for a world
  // rotation phi with sigmas (tilt, tilt, yaw): its covariance expressed
  // back in the world axes is diag(tilt^2, tilt^2, yaw^2).
  const Mat3 P_world = R * P.topLeftCorner<3, 3>() * R.transpose();
  const Mat3 D = Vec3(0.02 * 0.02, 0.02 * 0.02, 0.1 * 0.1).asDiagonal();
  EXPECT_LT((P_world - D).norm(), 1e-15) << P_world;
  // Not the diagonal in the IMU frame (what a copy without the block gives).
  EXPECT_GT((P.topLeftCorner<3, 3>() - D).norm(), 1e-3);
}

TEST(InitialStateCovarianceTest, MatchesTheSpreadOfWorldAxisPerturbations) {
  // Monte Carlo: world rotations phi ~ N(0, diag(tilt, tilt, yaw)^2) applied
  // on the left, read as the IMU-frame error Log(R^T Exp(phi) R).
  InitialStateSigmas s;
  s.tilt_rad = 0.01;
  s.yaw_rad = 0.05;
  const Mat3 R = ExpSO3(Vec3(-0.9, 0.3, 0.6));
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n01(0, 1);
  Mat3 C = Mat3::Zero();
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const Vec3 phi(s.tilt_rad * n01(rng), s.tilt_rad * n01(rng), s.yaw_rad * n01(rng));
    const Vec3 e = LogSO3(R.transpose() * ExpSO3(phi) * R);
    C += e * e.transpose() / n;
  }
  const Mat3 P = InitialStateCovariance(R, s).topLeftCorner<3, 3>();
  EXPECT_LT((C - P).norm(), 0.05 * P.norm()) << "MC\n" << C << "\nP\n" << P;
}

TEST(InitialStateCovarianceTest, ZeroTiltSigmaIsFlooredSoThePriorStaysInvertible) {
  InitialStateSigmas s;
  s.tilt_rad = 0.0;
  const InitialStateCovarianceMatrix P = InitialStateCovariance(Mat3::Identity(), s);
  EXPECT_DOUBLE_EQ(P(0, 0), 1e-8);
  EXPECT_DOUBLE_EQ(P(1, 1), 1e-8);
  EXPECT_EQ(P.llt().info(), Eigen::Success);
}

}  // namespace
}  // namespace nerfvins
