#include "server/estimator/initializer.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

// IMU of a device at rest with orientation R for `still_s`, then shaken.
std::deque<ImuSample> StillThenJerk(const Mat3& R, const Vec3& bg, const Vec3& ba, double still_s,
                                    double jerk_s, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, 1);
  std::deque<ImuSample> imu;
  const double rate = 200.0;
  const Vec3 f_still = R.transpose() * Vec3(0, 0, kGravity);
  for (int i = 0; i < static_cast<int>((still_s + jerk_s) * rate); ++i) {
    const double t = i / rate;
    ImuSample s;
    s.t_ns = 5'000'000'000 + static_cast<int64_t>(std::llround(t * 1e9));
    s.gyro = bg + 0.002 * Vec3(n(rng), n(rng), n(rng));
    s.accel = f_still + ba + 0.02 * Vec3(n(rng), n(rng), n(rng));
    if (t >= still_s) s.accel += 3.0 * Vec3(std::sin(40 * t), std::cos(33 * t), std::sin(27 * t));
    imu.push_back(s);
  }
  return imu;
}

TEST(InitializerTest, GravityAlignedRotationHasYawZero) {
  const Mat3 R = ExpSO3(Vec3(0.3, -0.2, 0.0));
  const Mat3 Rg = GravityAlignedRotation(R.transpose() * Vec3(0, 0, 1));
  // Same world z axis in the imu frame (roll/pitch), imu x projected on the
  // horizontal plane along world x (yaw 0).
  EXPECT_MATRIX_NEAR(Rg.transpose() * Vec3::UnitZ(), R.transpose() * Vec3::UnitZ(), 1e-12);
  const Vec3 x_world = Rg * Vec3::UnitX();
  EXPECT_NEAR(x_world.y(), 0.0, 1e-12);
  EXPECT_GT(x_world.x(), 0.0);
  EXPECT_NEAR(Rg.determinant(), 1.0, 1e-12);
}

TEST(InitializerTest, StillPeriodThenJerkInitializes) {
  const Mat3 R = ExpSO3(Vec3(0.2, -0.35, 1.0));
  const Vec3 bg(0.004, -0.002, 0.003), ba(0.0, 0.0, 0.0);
  ImuNoise noise{1.7e-4, 2e-5, 2e-3, 3e-3, 200};
  InitializerOptions o;
  StaticInitializer init(o, noise);
  const std::deque<ImuSample> imu = StillThenJerk(R, bg, ba, 2.5, 1.0, 3);
  // While only still data is buffered: waiting for the jerk.
  std::deque<ImuSample> still(imu.begin(), imu.begin() + 450);
  std::string why;
  EXPECT_FALSE(init.TryInitialize(still, &why).has_value());
  EXPECT_NE(why.find("jerk"), std::string::npos) << why;
  // With the jerk.
  auto s = init.TryInitialize(imu, &why);
  ASSERT_TRUE(s.has_value()) << why;
  // Starts at the end of the still window.
  EXPECT_NEAR(static_cast<double>(s->t_ns - imu.front().t_ns) * 1e-9, 2.5, 0.01);
  // Roll/pitch from gravity, gyro bias from the mean gyro.
  const Vec3 z_est = s->x.R_world_imu.transpose() * Vec3::UnitZ();
  const Vec3 z_true = R.transpose() * Vec3::UnitZ();
  EXPECT_LT(std::acos(std::min(1.0, z_est.dot(z_true))), 0.002);
  EXPECT_LT((s->x.bias_gyro - bg).norm(), 5e-4);
  EXPECT_EQ(s->x.bias_accel, Vec3::Zero());
  EXPECT_EQ(s->x.v_world_imu, Vec3::Zero());
  // The covariance is symmetric positive definite and correlates tilt with the accel bias.
  EXPECT_MATRIX_NEAR(s->P, s->P.transpose(), 1e-15);
  EXPECT_EQ(Eigen::LLT<Mat15>(s->P).info(), Eigen::Success);
  EXPECT_GT((s->P.block<3, 3>(0, 12)).norm(), 0.0);
}

TEST(InitializerTest, WithoutJerkAndNotStill) {
  const Mat3 R = ExpSO3(Vec3(-0.1, 0.05, 0.3));
  ImuNoise noise{1.7e-4, 2e-5, 2e-3, 3e-3, 200};
  InitializerOptions o;
  o.require_jerk = false;
  StaticInitializer init(o, noise);
  const std::deque<ImuSample> imu = StillThenJerk(R, Vec3::Zero(), Vec3::Zero(), 1.2, 1.0, 4);
  std::deque<ImuSample> still(imu.begin(), imu.begin() + 230);
  auto s = init.TryInitialize(still);
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->t_ns, still.back().t_ns);
  std::string why;
  EXPECT_FALSE(init.TryInitialize(imu, &why).has_value());  // the newest window moves
  EXPECT_NE(why.find("not still"), std::string::npos) << why;
  std::deque<ImuSample> short_buf(imu.begin(), imu.begin() + 50);
  EXPECT_FALSE(init.TryInitialize(short_buf, &why).has_value());
  EXPECT_NE(why.find("collecting"), std::string::npos) << why;
  InitializerOptions bad;
  bad.jerk_accel_std = 0.01;
  EXPECT_NE(bad.Validate().message().find("initializer.jerk_accel_std"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::estimator
