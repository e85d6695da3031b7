// GroundTruthInitialState and GroundTruthStartOf (the --init gt state of
// nerfvins-run, the stream client and the load test) and
// InitialStateCovariance (its tilt block).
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

TEST(GroundTruthStartTest, SkipsTheImagesThatHaveNoStateWithinTheImu) {
  const std::vector<GroundTruthState> gt = Samples({100, 200, 300, 400});
  // The IMU starts with the ground truth: the first image is used.
  Result<GroundTruthStart> s = GroundTruthStartOf(gt, {250, 350}, 100);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->first_image, 0u);
  EXPECT_EQ(s->state.t_ns, 200);
  // The IMU starts at 117 (a jittered first sample, the d455 sims): an image at 150 would start
  // from the state at 100, which no IMU sample precedes; the next image (230) starts from 200.
  s = GroundTruthStartOf(gt, {90, 150, 230, 330}, 117);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->first_image, 2u) << "90: before all states; 150: its state is before the IMU";
  EXPECT_EQ(s->state.t_ns, 200);
  // What is skipped lies before the state (the callers drop those images).
  EXPECT_LT(150, s->state.t_ns);
  // An image exactly at a state, and at the IMU's first sample.
  EXPECT_EQ(GroundTruthStartOf(gt, {200}, 200).value().state.t_ns, 200);
  // None qualifies: OUT_OF_RANGE with the times; no ground truth: NOT_FOUND.
  const Result<GroundTruthStart> late = GroundTruthStartOf(gt, {150, 900}, 450);
  EXPECT_EQ(late.status().code(), StatusCode::kOutOfRange);
  EXPECT_NE(late.status().message().find("first IMU sample at 450 ns"), std::string::npos);
  EXPECT_EQ(GroundTruthStartOf({}, {1}, 0).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(GroundTruthStartOf(gt, {}, 0).status().code(), StatusCode::kOutOfRange);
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
