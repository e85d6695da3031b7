#include "tools/sim/se3_spline.h"

#include <gtest/gtest.h>

#include <cmath>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"
#include "tools/sim/random.h"

namespace nerfvins::sim {
namespace {

// A spline with random but smooth control points (a wobbling, travelling body).
SE3Spline RandomSpline(uint64_t seed, int n = 40, double dt = 0.1) {
  GaussianRng rng(seed);
  std::vector<Quat> R;
  std::vector<Vec3> p;
  Quat q = Quat::Identity();
  Vec3 x = Vec3::Zero();
  for (int k = 0; k < n; ++k) {
    q = (q * ExpQuat(0.25 * Vec3(rng.Normal(), rng.Normal(), rng.Normal()))).normalized();
    x += 0.15 * Vec3(rng.Normal(), rng.Normal(), rng.Normal());
    R.push_back(q);
    p.push_back(x);
  }
  auto s = SE3Spline::Create(1.5, dt, R, p);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return *s;
}

TEST(SE3Spline, AnalyticDerivativesMatchNumericalDifferentiation) {
  const SE3Spline s = RandomSpline(7);
  GaussianRng rng(11);
  const double h = 1e-5;
  for (int trial = 0; trial < 200; ++trial) {
    const double t = s.t_min() + 2 * h + rng.Uniform() * (s.t_max() - s.t_min() - 4 * h);
    auto st = s.Evaluate(t);
    ASSERT_TRUE(st.ok());
    auto Tm = s.Pose(t - h), Tp = s.Pose(t + h);
    ASSERT_TRUE(Tm.ok() && Tp.ok());
    // omega_body: R^T dR/dt = [omega]x  =>  Log(R(t-h)^T R(t+h)) / 2h.
    const Vec3 omega_num = LogQuat(Tm->q().conjugate() * Tp->q()) / (2 * h);
    EXPECT_MATRIX_NEAR(st->omega_body, omega_num, 1e-6 * (1.0 + omega_num.norm()));
    // v_world, a_world: central differences of the position.
    const Vec3 v_num = (Tp->p() - Tm->p()) / (2 * h);
    EXPECT_MATRIX_NEAR(st->v_world, v_num, 1e-6 * (1.0 + v_num.norm()));
    const Vec3 a_num = (Tp->p() - 2 * st->T_world_body.p() + Tm->p()) / (h * h);
    EXPECT_MATRIX_NEAR(st->a_world, a_num, 2e-3 * (1.0 + a_num.norm()));
    // alpha_body: derivative of the analytic omega_body.
    auto sm = s.Evaluate(t - h), sp = s.Evaluate(t + h);
    ASSERT_TRUE(sm.ok() && sp.ok());
    const Vec3 alpha_num = (sp->omega_body - sm->omega_body) / (2 * h);
    EXPECT_MATRIX_NEAR(st->alpha_body, alpha_num, 1e-5 * (1.0 + alpha_num.norm()));
    const Vec3 a_from_v = (sp->v_world - sm->v_world) / (2 * h);
    EXPECT_MATRIX_NEAR(st->a_world, a_from_v, 1e-5 * (1.0 + a_from_v.norm()));
    // Specific force definition.
    EXPECT_MATRIX_NEAR(st->specific_force_body,
                       st->T_world_body.R().transpose() * (st->a_world - GravityWorld()), 1e-12);
    // Pose() and Evaluate() agree.
    auto T = s.Pose(t);
    EXPECT_TRUE(T->isApprox(st->T_world_body, 1e-12));
  }
}

TEST(SE3Spline, IsC2AcrossKnots) {
  const SE3Spline s = RandomSpline(3);
  const double eps = 1e-9;
  for (int k = 1; k < s.num_control_points() - 3; ++k) {
    const double t = s.t_min() + k * s.knot_spacing();
    auto a = s.Evaluate(t - eps), b = s.Evaluate(t + eps);
    ASSERT_TRUE(a.ok() && b.ok());
    EXPECT_MATRIX_NEAR(a->a_world, b->a_world, 1e-5);
    EXPECT_MATRIX_NEAR(a->omega_body, b->omega_body, 1e-6);
    EXPECT_MATRIX_NEAR(a->alpha_body, b->alpha_body, 1e-5);
  }
}

TEST(SE3Spline, StaticSplineMeasuresGravityOnly) {
  const Quat q = ExpQuat(Vec3(0.3, -0.2, 1.0));
  auto s =
      SE3Spline::Create(0.0, 0.1, std::vector<Quat>(6, q), std::vector<Vec3>(6, Vec3(1, 2, 3)));
  ASSERT_TRUE(s.ok());
  auto st = s->Evaluate(0.17);
  ASSERT_TRUE(st.ok());
  EXPECT_MATRIX_NEAR(st->omega_body, Vec3::Zero(), 1e-12);
  EXPECT_MATRIX_NEAR(st->v_world, Vec3::Zero(), 1e-12);
  EXPECT_MATRIX_NEAR(st->specific_force_body, q.conjugate() * Vec3(0, 0, 9.81), 1e-12);
}

TEST(SE3Spline, FitRecoversASplineFromItsSamples) {
  const SE3Spline truth = RandomSpline(5, 30, 0.1);
  std::vector<StampedPose> poses;
  for (double t = truth.t_min(); t <= truth.t_max() + 1e-12; t += 0.01) {
    StampedPose p;
    p.t_s = std::min(t, truth.t_max());
    p.T_world_body = *truth.Pose(p.t_s);
    poses.push_back(p);
  }
  SplineFitOptions opt;
  opt.knot_spacing_s = 0.1;
  SplineFitReport report;
  auto fit = SE3Spline::Fit(poses, opt, &report);
  ASSERT_TRUE(fit.ok()) << fit.status().ToString();
  EXPECT_EQ(fit->num_control_points(), truth.num_control_points());
  EXPECT_LT(report.max_position_m, 1e-6);
  EXPECT_LT(report.max_rotation_deg, 1e-5);
  for (double t = truth.t_min(); t < truth.t_max(); t += 0.0371) {
    auto a = truth.Evaluate(t), b = fit->Evaluate(t);
    EXPECT_MATRIX_NEAR(a->omega_body, b->omega_body, 1e-4);
    EXPECT_MATRIX_NEAR(a->a_world, b->a_world, 1e-3);
  }
}

TEST(SE3Spline, FitFollowsTheArTableTrajectory) {
  NV_REQUIRE_SHARED(path, "data/trajectories/ar_table_01.txt");
  auto poses = ReadTumTrajectory(path);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  const double t0 = poses->front().t_s;
  for (auto& p : *poses) p.t_s -= t0;
  SplineFitReport r;
  auto s = SE3Spline::Fit(*poses, SplineFitOptions(), &r);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  std::printf(
      "ar_table_01 fit, knot spacing %.4f s, %d control points: RMS %.3f mm / %.4f deg, "
      "max %.3f mm / %.4f deg\n",
      r.knot_spacing_s, r.num_control_points, r.rms_position_m * 1e3, r.rms_rotation_deg,
      r.max_position_m * 1e3, r.max_rotation_deg);
  EXPECT_EQ(r.num_poses, static_cast<int>(poses->size()));
  EXPECT_NEAR(r.knot_spacing_s, 0.05, 1e-3);
  EXPECT_LT(r.rms_position_m, 0.3e-3);
  EXPECT_LT(r.rms_rotation_deg, 0.1);
  EXPECT_LT(r.max_position_m, 2e-3);
  EXPECT_LT(r.max_rotation_deg, 0.5);
  EXPECT_DOUBLE_EQ(s->t_min(), 0.0);
  EXPECT_NEAR(s->t_max(), poses->back().t_s, 1e-9);
}

TEST(SE3Spline, RejectsBadInput) {
  EXPECT_FALSE(SE3Spline::Create(0, 0.1, std::vector<Quat>(3, Quat::Identity()),
                                 std::vector<Vec3>(3, Vec3::Zero()))
                   .ok());
  EXPECT_FALSE(SE3Spline::Create(0, -0.1, std::vector<Quat>(5, Quat::Identity()),
                                 std::vector<Vec3>(5, Vec3::Zero()))
                   .ok());
  EXPECT_FALSE(SE3Spline::Create(0, 0.1, std::vector<Quat>(5, Quat::Identity()),
                                 std::vector<Vec3>(4, Vec3::Zero()))
                   .ok());
  std::vector<StampedPose> poses(10);
  for (int i = 0; i < 10; ++i) poses[i].t_s = 0.01 * i;
  poses[5].t_s = poses[4].t_s;
  auto fit = SE3Spline::Fit(poses);
  ASSERT_FALSE(fit.ok());
  EXPECT_NE(fit.status().message().find("pose 5"), std::string::npos) << fit.status().ToString();
  poses[5].t_s = 0.05;
  SplineFitOptions bad;
  bad.knot_spacing_s = 0.0;
  EXPECT_FALSE(SE3Spline::Fit(poses, bad).ok());
  // Too few poses for the knots.
  SplineFitOptions fine;
  fine.knot_spacing_s = 0.005;
  EXPECT_FALSE(SE3Spline::Fit(poses, fine).ok());
}

TEST(SE3Spline, OutOfRangeIsAnError) {
  const SE3Spline s = RandomSpline(1);
  auto before = s.Evaluate(s.t_min() - 1e-6);
  ASSERT_FALSE(before.ok());
  EXPECT_EQ(before.status().code(), StatusCode::kOutOfRange);
  EXPECT_FALSE(s.Pose(s.t_max() + 1e-6).ok());
  EXPECT_TRUE(s.Evaluate(s.t_min()).ok());
  EXPECT_TRUE(s.Evaluate(s.t_max()).ok());
}

}  // namespace
}  // namespace nerfvins::sim
