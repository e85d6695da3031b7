#include "nerfvins/sdk/lie.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

Vec3 RandomVec(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return Vec3(u(rng), u(rng), u(rng));
}

TEST(Lie, ExpLogRoundTrip) {
  std::mt19937 rng(7);
  for (int i = 0; i < 200; ++i) {
    const Vec3 phi = RandomVec(rng, 1.5);
    EXPECT_MATRIX_NEAR(LogSO3(ExpSO3(phi)), phi, 1e-10);
    EXPECT_MATRIX_NEAR(LogQuat(ExpQuat(phi)), phi, 1e-10);
    EXPECT_MATRIX_NEAR(ExpQuat(phi).toRotationMatrix(), ExpSO3(phi), 1e-12);
  }
  // Small angles take the series branch.
  const Vec3 tiny(1e-10, -2e-10, 3e-11);
  EXPECT_MATRIX_NEAR(LogQuat(ExpQuat(tiny)), tiny, 1e-18);
  EXPECT_MATRIX_NEAR(ExpSO3(tiny), Mat3::Identity() + Skew(tiny), 1e-18);
}

TEST(Lie, SkewVee) {
  const Vec3 a(0.3, -1.2, 2.0), b(-0.7, 0.1, 0.4);
  EXPECT_MATRIX_NEAR(Skew(a) * b, a.cross(b), 1e-15);
  EXPECT_MATRIX_NEAR(Vee(Skew(a)), a, 1e-15);
}

TEST(Lie, RightJacobianMatchesNumerical) {
  std::mt19937 rng(3);
  for (int i = 0; i < 20; ++i) {
    const Vec3 phi = RandomVec(rng, 1.2);
    // d/d(delta) Log(Exp(phi)^-1 Exp(phi + delta)) at 0 = Jr(phi).
    auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
      return LogSO3(ExpSO3(phi).transpose() * ExpSO3(phi + Vec3(d)));
    };
    const Eigen::MatrixXd J = testkit::NumericalJacobian(f, Eigen::VectorXd::Zero(3));
    EXPECT_MATRIX_NEAR(RightJacobianSO3(phi), J, 1e-7);
    EXPECT_MATRIX_NEAR(RightJacobianInvSO3(phi) * RightJacobianSO3(phi), Mat3::Identity(), 1e-10);
    // Jl(phi) = Exp(phi) Jr(phi).
    EXPECT_MATRIX_NEAR(LeftJacobianSO3(phi), ExpSO3(phi) * RightJacobianSO3(phi), 1e-10);
  }
}

TEST(Lie, SE3ComposeInverseExpLog) {
  std::mt19937 rng(11);
  for (int i = 0; i < 50; ++i) {
    Vec6 xi;
    xi << RandomVec(rng, 2.0), RandomVec(rng, 1.4);
    const SE3d T = SE3d::Exp(xi);
    EXPECT_MATRIX_NEAR(T.Log(), xi, 1e-9);
    EXPECT_TRUE((T * T.inverse()).isApprox(SE3d::Identity(), 1e-12));
    const Vec3 x = RandomVec(rng, 3.0);
    EXPECT_MATRIX_NEAR(T * x, (T.matrix() * x.homogeneous()).head<3>(), 1e-12);
    // Adjoint: T Exp(eta) T^-1 = Exp(Ad(T) eta).
    Vec6 eta;
    eta << RandomVec(rng, 0.5), RandomVec(rng, 0.5);
    EXPECT_MATRIX_NEAR((T * SE3d::Exp(eta) * T.inverse()).matrix(),
                       SE3d::Exp(T.Adjoint() * eta).matrix(), 1e-9);
  }
}

TEST(Lie, ChainsReadLeftToRight) {
  const SE3d T_world_imu(ExpQuat(Vec3(0.1, 0.2, -0.3)), Vec3(1, 2, 3));
  const SE3d T_imu_cam(ExpQuat(Vec3(-1.5, 0.0, 0.1)), Vec3(0.05, 0.0, -0.02));
  const SE3d T_world_cam = T_world_imu * T_imu_cam;
  const Vec3 p_cam(0.3, -0.2, 2.0);
  EXPECT_MATRIX_NEAR(T_world_cam * p_cam, T_world_imu * (T_imu_cam * p_cam), 1e-12);
}

TEST(Lie, Sim3ActsOnPointsAndPoses) {
  const Sim3d S(2.5, ExpQuat(Vec3(0.3, -0.1, 0.9)), Vec3(-1, 4, 0.5));
  const Vec3 x(0.4, 1.1, -2.0);
  EXPECT_MATRIX_NEAR(S * x, (S.matrix() * x.homogeneous()).head<3>(), 1e-12);
  EXPECT_MATRIX_NEAR(S.inverse() * (S * x), x, 1e-12);
  const Sim3d SS = S * S.inverse();
  EXPECT_NEAR(SS.scale(), 1.0, 1e-12);
  EXPECT_MATRIX_NEAR(SS.p(), Vec3::Zero(), 1e-12);
  // Pose mapping: the camera's origin maps like a point, its rotation rotates.
  const SE3d T_world_cam(ExpQuat(Vec3(0.2, 0.0, 0.1)), Vec3(1, 1, 1));
  const SE3d T_map_cam = S * T_world_cam;
  EXPECT_MATRIX_NEAR(T_map_cam.p(), S * T_world_cam.p(), 1e-12);
  EXPECT_NEAR(T_map_cam.q().angularDistance(S.q() * T_world_cam.q()), 0.0, 1e-12);
}

TEST(Lie, InterpolateEndpointsAndMidpoint) {
  const SE3d a(ExpQuat(Vec3(0, 0, 0.2)), Vec3(0, 0, 0));
  const SE3d b(ExpQuat(Vec3(0, 0, 0.6)), Vec3(2, 0, 0));
  EXPECT_TRUE(Interpolate(a, b, 0.0).isApprox(a, 1e-12));
  EXPECT_TRUE(Interpolate(a, b, 1.0).isApprox(b, 1e-12));
  const SE3d m = Interpolate(a, b, 0.5);
  EXPECT_MATRIX_NEAR(m.p(), Vec3(1, 0, 0), 1e-12);
  EXPECT_NEAR(LogQuat(m.q()).z(), 0.4, 1e-12);
}

TEST(Lie, NearestRotationIsOrthonormal) {
  Mat3 M = ExpSO3(Vec3(0.4, 0.2, -0.7));
  M(0, 1) += 0.01;
  const Mat3 R = NearestRotation(M);
  EXPECT_MATRIX_NEAR(R * R.transpose(), Mat3::Identity(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_LT((R - M).norm(), 0.02);
}

}  // namespace
}  // namespace nerfvins
