#include "tools/eval/eval.h"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "tests/testkit/testkit.h"

namespace nerfvins::eval {
namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr AlignMode kAllModes[] = {AlignMode::kPosYaw, AlignMode::kSE3, AlignMode::kSim3,
                                   AlignMode::kNone};

// A smooth, non-planar 3D trajectory (a wobbling loop drifting along x) with
// orientations turning about all axes; about 1 m/s, dt = 0.05 s.
std::vector<StampedPose> MakeTrajectory(size_t n, double t0 = 100.0) {
  std::vector<StampedPose> out;
  for (size_t k = 0; k < n; ++k) {
    const double t = 0.05 * static_cast<double>(k);
    StampedPose p;
    p.t_s = t0 + t;
    const Vec3 pos(2.0 * std::cos(0.5 * t) + 0.3 * t, 1.5 * std::sin(0.7 * t),
                   1.0 + 0.4 * std::sin(0.3 * t));
    const Quat q = ExpQuat(Vec3(0.3 * std::sin(t), 0.2 * std::cos(0.5 * t), 0.0)) *
                   ExpQuat(Vec3(0.0, 0.0, 0.8 * t));
    p.T_world_body = SE3d(q, pos);
    out.push_back(p);
  }
  return out;
}

// est = T^-1 * gt for every pose, so that the alignment should be T_gt_est = T.
std::vector<StampedPose> Transform(const std::vector<StampedPose>& gt, const Sim3d& T_gt_est) {
  const Sim3d inv = T_gt_est.inverse();
  std::vector<StampedPose> est = gt;
  for (StampedPose& p : est) p.T_world_body = inv * p.T_world_body;
  return est;
}

EvalOptions Options(AlignMode mode) {
  EvalOptions o;
  o.align = mode;
  return o;
}

void ExpectSim3Near(const Sim3d& a, const Sim3d& b, double tol) {
  EXPECT_NEAR(a.scale(), b.scale(), tol);
  EXPECT_NEAR(a.q().angularDistance(b.q()), 0.0, tol);
  EXPECT_MATRIX_NEAR(a.p(), b.p(), tol);
}

void ExpectAllStats(const ErrorStats& s, double value, double tol) {
  EXPECT_NEAR(s.rmse, value, tol);
  EXPECT_NEAR(s.mean, value, tol);
  EXPECT_NEAR(s.median, value, tol);
  EXPECT_NEAR(s.max, value, tol);
}

TEST(EvalOptions, Validate) {
  EXPECT_TRUE(EvalOptions().Validate().ok());
  EvalOptions o;
  o.max_dt_s = -1;
  EXPECT_NE(o.Validate().message().find("eval.max_dt_s"), std::string::npos);
  o = EvalOptions();
  o.rpe_segments_m = {1.0, 0.0};
  EXPECT_NE(o.Validate().message().find("eval.rpe_segments_m[1]"), std::string::npos);
  o.rpe_segments_m = {1.0, 2.0, 1.0};
  EXPECT_NE(o.Validate().message().find("duplicates"), std::string::npos);
  o = EvalOptions();
  o.recall_thresholds_cm = {1.0, NAN};
  EXPECT_NE(o.Validate().message().find("eval.recall_thresholds_cm[1]"), std::string::npos);
}

TEST(EvalParse, AlignModeAndNumberList) {
  for (AlignMode m : kAllModes) {
    const auto parsed = ParseAlignMode(AlignModeName(m));
    ASSERT_TRUE(parsed.ok());
    EXPECT_EQ(*parsed, m);
  }
  const auto bad = ParseAlignMode("umeyama");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("posyaw, se3, sim3, none"), std::string::npos);

  const auto list = ParseNumberList("1, 2.5,4");
  ASSERT_TRUE(list.ok());
  EXPECT_EQ(*list, (std::vector<double>{1.0, 2.5, 4.0}));
  const auto empty_entry = ParseNumberList("1,,2");
  ASSERT_FALSE(empty_entry.ok());
  EXPECT_NE(empty_entry.status().message().find("entry 2"), std::string::npos);
  const auto junk = ParseNumberList("1,2m");
  ASSERT_FALSE(junk.ok());
  EXPECT_NE(junk.status().message().find("'2m'"), std::string::npos);
  EXPECT_FALSE(ParseNumberList("").ok());
  EXPECT_FALSE(ParseNumberList("inf").ok());
}

TEST(EvalTrajectories, GroundTruthAgainstItselfIsZeroUnderEveryAlignment) {
  const std::vector<StampedPose> gt = MakeTrajectory(2000);
  for (AlignMode mode : kAllModes) {
    SCOPED_TRACE(AlignModeName(mode));
    const auto r = EvaluateTrajectories(gt, gt, Options(mode));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->num_associated, gt.size());
    EXPECT_EQ(r->num_unmatched, 0u);
    EXPECT_EQ(r->max_abs_dt_s, 0.0);
    ExpectSim3Near(r->T_gt_est, Sim3d::Identity(), 1e-9);
    ExpectAllStats(r->ate_trans_cm, 0.0, 1e-9);
    ExpectAllStats(r->ate_rot_deg, 0.0, 1e-9);
    ASSERT_EQ(r->rpe.size(), 5u);
    for (const RpeSegment& seg : r->rpe) {
      EXPECT_GT(seg.trans_cm.count, 100u) << seg.length_m;
      EXPECT_EQ(seg.trans_err_cm.size(), seg.trans_cm.count);
      EXPECT_LE(seg.trans_cm.max, 1e-9);
      EXPECT_LE(seg.rot_deg.max, 1e-9);
    }
    for (const RecallPoint& p : r->recall) EXPECT_EQ(p.percent, 100.0);
    EXPECT_FALSE(r->nees.available());
  }
}

TEST(EvalTrajectories, RecoversKnownRigidAndSimilarityTransforms) {
  const std::vector<StampedPose> gt = MakeTrajectory(600);
  const Sim3d rigid(1.0, ExpQuat(Vec3(0.3, -0.2, 1.1)), Vec3(1.0, -2.0, 0.5));
  const Sim3d similar(1.7, ExpQuat(Vec3(-0.5, 0.4, 2.0)), Vec3(-3.0, 0.25, 4.0));
  const Sim3d yaw(1.0, ExpQuat(Vec3(0.0, 0.0, -2.4)), Vec3(0.7, 0.1, -0.3));
  struct Case {
    AlignMode mode;
    Sim3d T;
  };
  for (const Case& c : {Case{AlignMode::kSE3, rigid}, Case{AlignMode::kSim3, similar},
                        Case{AlignMode::kSim3, rigid}, Case{AlignMode::kPosYaw, yaw}}) {
    SCOPED_TRACE(AlignModeName(c.mode));
    const auto r = EvaluateTrajectories(Transform(gt, c.T), gt, Options(c.mode));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ExpectSim3Near(r->T_gt_est, c.T, 1e-9);
    ExpectAllStats(r->ate_trans_cm, 0.0, 1e-9);
    ExpectAllStats(r->ate_rot_deg, 0.0, 1e-9);
    for (const RpeSegment& seg : r->rpe) {
      EXPECT_LE(seg.trans_cm.max, 1e-9);
      EXPECT_LE(seg.rot_deg.max, 1e-9);
    }
  }
  // se3 does not absorb a scale: the errors stay.
  const auto r = EvaluateTrajectories(Transform(gt, similar), gt, Options(AlignMode::kSE3));
  ASSERT_TRUE(r.ok());
  EXPECT_GT(r->ate_trans_cm.rmse, 10.0);
}

TEST(EvalTrajectories, NoAlignmentReportsTheKnownOffsetExactly) {
  const std::vector<StampedPose> gt = MakeTrajectory(500);
  // A pure translation of 3 cm.
  std::vector<StampedPose> est = gt;
  for (StampedPose& p : est) p.T_world_body.set_p(p.T_world_body.p() + Vec3(0.0, 0.03, 0.0));
  auto r = EvaluateTrajectories(est, gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  ExpectAllStats(r->ate_trans_cm, 3.0, 1e-9);
  ExpectAllStats(r->ate_rot_deg, 0.0, 1e-9);
  for (const RpeSegment& seg : r->rpe) EXPECT_LE(seg.trans_cm.max, 1e-9);  // relative motion intact
  EXPECT_EQ(r->recall[2].percent, 100.0);                                  // 5 cm
  EXPECT_EQ(r->recall[1].percent, 0.0);                                    // 2.5 cm

  // A body-frame rotation of 4 degrees about a fixed axis.
  est = gt;
  const Quat dq = ExpQuat(4.0 * kDeg * Vec3(1.0, 2.0, 2.0) / 3.0);
  for (StampedPose& p : est) p.T_world_body.set_q(p.T_world_body.q() * dq);
  r = EvaluateTrajectories(est, gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  ExpectAllStats(r->ate_rot_deg, 4.0, 1e-9);
  ExpectAllStats(r->ate_trans_cm, 0.0, 1e-9);

  // A world rotation of 10 degrees of the whole trajectory: every orientation
  // is off by exactly 10 degrees; positions by |p - R p|.
  const SE3d W(ExpQuat(10.0 * kDeg * Vec3(0.0, 0.6, 0.8)), Vec3::Zero());
  est = gt;
  for (StampedPose& p : est) p.T_world_body = W * p.T_world_body;
  r = EvaluateTrajectories(est, gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  ExpectAllStats(r->ate_rot_deg, 10.0, 1e-9);
  for (size_t i = 0; i < gt.size(); ++i) {
    const Vec3 p = gt[i].T_world_body.p();
    EXPECT_NEAR(r->trans_err_cm[i], (p - W * p).norm() * 100.0, 1e-9);
  }
}

// Pairs of poses share one ground-truth position; the estimate puts +e and -e
// on the two, so the offsets cancel in every alignment's normal equations
// (centroids, cross-covariance, yaw sums) and the alignment stays the identity.
TEST(EvalTrajectories, KnownNoisePatternGivesClosedFormStatistics) {
  const std::vector<StampedPose> base = MakeTrajectory(400);
  std::vector<StampedPose> gt, est;
  const Vec3 u = Vec3(1.0, 2.0, -2.0) / 3.0;  // unit axis of the position offsets
  const Vec3 w = Vec3(2.0, -1.0, 2.0) / 3.0;  // unit axis of the rotation offsets
  const double mag_cm[4] = {1.0, 2.0, 3.0, 4.0};
  const double ang_deg[4] = {0.5, 1.0, 1.5, 2.0};
  for (size_t k = 0; k < base.size(); ++k) {
    for (int sign : {1, -1}) {
      StampedPose g = base[k];
      g.t_s = 100.0 + 0.1 * static_cast<double>(k) + (sign > 0 ? 0.0 : 0.05);
      StampedPose e = g;
      e.T_world_body.set_p(g.T_world_body.p() + sign * 0.01 * mag_cm[k % 4] * u);
      e.T_world_body.set_q(g.T_world_body.q() * ExpQuat(sign * ang_deg[k % 4] * kDeg * w));
      gt.push_back(g);
      est.push_back(e);
    }
  }
  for (AlignMode mode : {AlignMode::kNone, AlignMode::kPosYaw, AlignMode::kSE3}) {
    SCOPED_TRACE(AlignModeName(mode));
    EvalOptions o = Options(mode);
    o.recall_thresholds_cm = {0.5, 1.5, 2.5, 3.5, 5.0};
    const auto r = EvaluateTrajectories(est, gt, o);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ExpectSim3Near(r->T_gt_est, Sim3d::Identity(), 1e-9);
    EXPECT_EQ(r->ate_trans_cm.count, 800u);
    EXPECT_NEAR(r->ate_trans_cm.mean, 2.5, 1e-9);
    EXPECT_NEAR(r->ate_trans_cm.median, 2.5, 1e-9);
    EXPECT_NEAR(r->ate_trans_cm.rmse, std::sqrt(7.5), 1e-9);
    EXPECT_NEAR(r->ate_trans_cm.max, 4.0, 1e-9);
    EXPECT_NEAR(r->ate_rot_deg.mean, 1.25, 1e-9);
    EXPECT_NEAR(r->ate_rot_deg.median, 1.25, 1e-9);
    EXPECT_NEAR(r->ate_rot_deg.rmse, std::sqrt(1.875), 1e-9);
    EXPECT_NEAR(r->ate_rot_deg.max, 2.0, 1e-9);
    // A quarter of the poses per magnitude (thresholds between the magnitudes).
    const std::vector<double> expected = {0.0, 25.0, 50.0, 75.0, 100.0};
    ASSERT_EQ(r->recall.size(), expected.size());
    for (size_t k = 0; k < expected.size(); ++k) {
      EXPECT_EQ(r->recall[k].threshold_cm, o.recall_thresholds_cm[k]);
      EXPECT_NEAR(r->recall[k].percent, expected[k], 1e-9);
    }
  }
}

TEST(EvalTrajectories, PosYawRecoversYawButNotRoll) {
  const std::vector<StampedPose> gt = MakeTrajectory(600);
  const double roll = 3.0 * kDeg;
  // A world roll of the whole trajectory (about x), plus yaw and translation.
  const Sim3d T(1.0, ExpQuat(Vec3(0.0, 0.0, 0.9)) * ExpQuat(Vec3(roll, 0.0, 0.0)),
                Vec3(0.5, -1.0, 0.2));
  const auto se3 = EvaluateTrajectories(Transform(gt, T), gt, Options(AlignMode::kSE3));
  ASSERT_TRUE(se3.ok());
  ExpectAllStats(se3->ate_rot_deg, 0.0, 1e-9);
  const auto posyaw = EvaluateTrajectories(Transform(gt, T), gt, Options(AlignMode::kPosYaw));
  ASSERT_TRUE(posyaw.ok());
  // The residual rotation Rz(d) Rx(roll) has an angle >= roll for any yaw d.
  for (double e : posyaw->rot_err_deg) EXPECT_GE(e, 3.0 - 1e-9);
  EXPECT_GT(posyaw->ate_trans_cm.rmse, 1.0);
  const Vec3 axis = LogQuat(posyaw->T_gt_est.q());
  EXPECT_NEAR(axis.head<2>().norm(), 0.0, 1e-12);  // posyaw rotates about z only

  // Orientations rolled, positions untouched: the alignment is the identity and
  // the roll is the error of every pose, exactly.
  std::vector<StampedPose> est = gt;
  for (StampedPose& p : est)
    p.T_world_body.set_q(ExpQuat(Vec3(roll, 0.0, 0.0)) * p.T_world_body.q());
  const auto r = EvaluateTrajectories(est, gt, Options(AlignMode::kPosYaw));
  ASSERT_TRUE(r.ok());
  ExpectSim3Near(r->T_gt_est, Sim3d::Identity(), 1e-9);
  ExpectAllStats(r->ate_rot_deg, 3.0, 1e-9);
  ExpectAllStats(r->ate_trans_cm, 0.0, 1e-9);
}

// Horn (1987), "Closed-form solution of absolute orientation using unit
// quaternions": the rotation is the top eigenvector of a 4x4 symmetric matrix.
// An independent check of Eigen::umeyama's SVD route.
Sim3d HornReference(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, bool with_scale) {
  Vec3 ms = Vec3::Zero(), md = Vec3::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    ms += src[i];
    md += dst[i];
  }
  ms /= double(src.size());
  md /= double(src.size());
  Mat3 M = Mat3::Zero();
  double ss = 0.0;
  for (size_t i = 0; i < src.size(); ++i) {
    M += (src[i] - ms) * (dst[i] - md).transpose();
    ss += (src[i] - ms).squaredNorm();
  }
  const double Sxx = M(0, 0), Sxy = M(0, 1), Sxz = M(0, 2), Syx = M(1, 0), Syy = M(1, 1),
               Syz = M(1, 2), Szx = M(2, 0), Szy = M(2, 1), Szz = M(2, 2);
  Eigen::Matrix4d N;
  N << Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx,  //
      Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz,   //
      Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy,  //
      Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz;
  // The top eigenvector of N is the top singular vector of the positive
  // semidefinite N + |N| I (Jacobi SVD; GCC 12 warns spuriously inside Eigen's
  // symmetric tridiagonalization).
  const Eigen::Matrix4d shifted = N + N.norm() * Eigen::Matrix4d::Identity();
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(shifted, Eigen::ComputeFullU);
  const Eigen::Vector4d v = svd.matrixU().col(0);
  const Quat q(v(0), v(1), v(2), v(3));
  const Mat3 R = q.normalized().toRotationMatrix();
  double sdot = 0.0;
  for (size_t i = 0; i < src.size(); ++i) sdot += (dst[i] - md).dot(R * (src[i] - ms));
  const double s = with_scale ? sdot / ss : 1.0;
  return Sim3d(s, q, md - s * (R * ms));
}

TEST(EvalAlign, UmeyamaMatchesHornOnRandomPointSets) {
  std::mt19937 rng(20240611);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_int_distribution<int> count(3, 60);
  std::uniform_real_distribution<double> scale(0.3, 3.0);
  auto rand_vec = [&](double sigma) -> Vec3 {
    return Vec3(gauss(rng), gauss(rng), gauss(rng)) * sigma;
  };
  for (int trial = 0; trial < 40; ++trial) {
    SCOPED_TRACE(trial);
    const size_t n = static_cast<size_t>(count(rng));
    const Sim3d T(scale(rng), ExpQuat(rand_vec(1.5)), rand_vec(5.0));
    const double noise = (trial % 2 == 0) ? 0.0 : 0.05;
    std::vector<Vec3> src, dst;
    for (size_t i = 0; i < n; ++i) {
      src.push_back(rand_vec(2.0));
      dst.push_back(T * src.back() + rand_vec(noise));
    }
    for (bool with_scale : {false, true}) {
      const auto est = AlignUmeyama(src, dst, with_scale);
      ASSERT_TRUE(est.ok()) << est.status().ToString();
      ExpectSim3Near(*est, HornReference(src, dst, with_scale), 1e-9);
      if (noise == 0.0 && with_scale) ExpectSim3Near(*est, T, 1e-9);
      if (!with_scale) {
        EXPECT_EQ(est->scale(), 1.0);
      }
    }
  }
}

TEST(EvalAlign, DegenerateInputsAreRejectedWithClearMessages) {
  const std::vector<Vec3> two = {Vec3(0, 0, 0), Vec3(1, 0, 0)};
  auto r = AlignUmeyama(two, two, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("at least 3"), std::string::npos);

  const std::vector<Vec3> same(10, Vec3(1.0, 2.0, 3.0));
  r = AlignUmeyama(same, same, true);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("identical"), std::string::npos);
  r = AlignPositionYaw(same, same);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("degenerate"), std::string::npos);

  std::vector<Vec3> line;
  for (int i = 0; i < 10; ++i) line.push_back(Vec3(0.5 * i, 0.0, 0.0));
  r = AlignUmeyama(line, line, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("collinear"), std::string::npos);
  EXPECT_TRUE(AlignPositionYaw(line, line).ok());  // a horizontal line fixes the yaw

  std::vector<Vec3> vertical;
  for (int i = 0; i < 10; ++i) vertical.push_back(Vec3(1.0, 1.0, 0.5 * i));
  r = AlignPositionYaw(vertical, vertical);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("yaw is not determined"), std::string::npos);

  EXPECT_FALSE(AlignUmeyama(line, two, false).ok());  // size mismatch

  // Through EvaluateTrajectories: two poses are too few for se3 / sim3.
  std::vector<StampedPose> poses = MakeTrajectory(2);
  for (AlignMode mode : {AlignMode::kSE3, AlignMode::kSim3}) {
    const auto e = EvaluateTrajectories(poses, poses, Options(mode));
    ASSERT_FALSE(e.ok());
    EXPECT_NE(e.status().message().find("at least 3 associated poses, got 2"), std::string::npos);
  }
  EXPECT_TRUE(EvaluateTrajectories(poses, poses, Options(AlignMode::kNone)).ok());
}

Mat3 RandomCovariance(std::mt19937& rng, double sigma_min, double sigma_max) {
  std::uniform_real_distribution<double> u(sigma_min, sigma_max);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Mat3 U = ExpSO3(Vec3(gauss(rng), gauss(rng), gauss(rng)));
  const Vec3 sigma(u(rng), u(rng), u(rng));
  return U * sigma.cwiseAbs2().asDiagonal() * U.transpose();
}

Vec3 Sample(std::mt19937& rng, const Mat3& P) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  const Mat3 L = P.llt().matrixL();
  return L * Vec3(gauss(rng), gauss(rng), gauss(rng));
}

// Errors drawn from the stated covariances, with the stated conventions:
// R_gt = R_est Exp(dtheta) (body frame), p_gt - p_est ~ N(0, P) in the world.
struct NeesFixture {
  std::vector<StampedPose> gt, est;
  explicit NeesFixture(size_t n, double cov_factor) {
    std::mt19937 rng(99);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (size_t k = 0; k < n; ++k) {
      StampedPose g;
      g.t_s = 5.0 + 0.01 * static_cast<double>(k);
      const double t = 0.01 * static_cast<double>(k);
      g.T_world_body =
          SE3d(ExpQuat(Vec3(gauss(rng), gauss(rng), gauss(rng))),
               Vec3(3.0 * std::cos(0.2 * t), 2.0 * std::sin(0.3 * t), 0.5 * std::sin(t)));
      const Mat3 P_rot = RandomCovariance(rng, 0.1 * kDeg, 2.0 * kDeg);
      const Mat3 P_pos = RandomCovariance(rng, 0.005, 0.05);
      const Vec3 dtheta = Sample(rng, P_rot);
      const Vec3 e_p = Sample(rng, P_pos);
      StampedPose e = g;
      e.T_world_body = SE3d(g.T_world_body.q() * ExpQuat(-dtheta), g.T_world_body.p() - e_p);
      e.cov_rotation = cov_factor * P_rot;
      e.cov_position = cov_factor * P_pos;
      gt.push_back(g);
      est.push_back(e);
    }
  }
};

// With N poses the mean of chi^2(3) samples has a standard deviation of
// sqrt(6 / N) = 0.017 for N = 20000; the bounds are 4 of those.
TEST(EvalNees, MatchesTheDegreesOfFreedomWhenConsistent) {
  const NeesFixture f(20000, 1.0);
  const auto r = EvaluateTrajectories(f.est, f.gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  ASSERT_TRUE(r->nees.available());
  EXPECT_EQ(r->nees.count_ori, 20000u);
  EXPECT_EQ(r->nees.count_pos, 20000u);
  EXPECT_EQ(r->nees.skipped, 0u);
  EXPECT_NEAR(r->nees.mean_ori, 3.0, 0.07);
  EXPECT_NEAR(r->nees.mean_pos, 3.0, 0.07);

  // The estimate in another world frame: aligned by se3, its position
  // covariance rotated with it; the body-frame orientation covariance as is.
  const SE3d W(ExpQuat(Vec3(0.4, -1.2, 2.5)), Vec3(10.0, -4.0, 2.0));
  std::vector<StampedPose> moved = f.est;
  for (StampedPose& p : moved) {
    p.T_world_body = W * p.T_world_body;
    p.cov_position = W.R() * (*p.cov_position) * W.R().transpose();
  }
  const auto a = EvaluateTrajectories(moved, f.gt, Options(AlignMode::kSE3));
  ASSERT_TRUE(a.ok());
  ExpectSim3Near(a->T_gt_est, Sim3d(W.inverse()), 2e-3);
  EXPECT_NEAR(a->nees.mean_ori, 3.0, 0.07);
  EXPECT_NEAR(a->nees.mean_pos, 3.0, 0.07);
}

TEST(EvalNees, FourTimesTheCovarianceGivesAQuarter) {
  const NeesFixture f(20000, 4.0);
  const auto r = EvaluateTrajectories(f.est, f.gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->nees.mean_ori, 0.75, 0.0175);
  EXPECT_NEAR(r->nees.mean_pos, 0.75, 0.0175);
}

TEST(EvalNees, PerPoseValuesAndUnusableCovariances) {
  NeesFixture f(10, 1.0);
  // Pose 0: exactly known NEES. dtheta = (0.01, 0, 0) rad with variance 1e-4
  // gives 1; e_p = (0, 0.02, 0) m with variance 1e-4 gives 4.
  f.est[0].T_world_body = SE3d(f.gt[0].T_world_body.q() * ExpQuat(Vec3(-0.01, 0, 0)),
                               f.gt[0].T_world_body.p() - Vec3(0, 0.02, 0));
  f.est[0].cov_rotation = 1e-4 * Mat3::Identity();
  f.est[0].cov_position = 1e-4 * Mat3::Identity();
  f.est[1].cov_position = Mat3::Zero();  // not positive definite
  f.est[2].cov_rotation.reset();         // no covariance columns
  f.est[2].cov_position.reset();
  const auto r = EvaluateTrajectories(f.est, f.gt, Options(AlignMode::kNone));
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->nees_ori[0], 1.0, 1e-9);
  EXPECT_NEAR(r->nees_pos[0], 4.0, 1e-9);
  EXPECT_TRUE(std::isnan(r->nees_pos[1]));
  EXPECT_TRUE(std::isnan(r->nees_ori[2]));
  EXPECT_EQ(r->nees.skipped, 1u);
  EXPECT_EQ(r->nees.count_ori, 9u);
  EXPECT_EQ(r->nees.count_pos, 8u);
}

// A straight line along x in steps of 1/16 m (exact in binary) and an estimate
// with a 1 % scale error: every segment of length L has a relative
// translation error of exactly 0.01 L.
TEST(EvalRpe, StraightLineWithScaleDrift) {
  const size_t n = 16 * 40 + 1;  // 40 m
  std::vector<StampedPose> gt, est;
  for (size_t k = 0; k < n; ++k) {
    StampedPose g;
    g.t_s = 0.1 * static_cast<double>(k);
    g.T_world_body = SE3d(Quat::Identity(), Vec3(static_cast<double>(k) / 16.0, 0.0, 1.0));
    StampedPose e = g;
    e.T_world_body.set_p(Vec3(1.01 * static_cast<double>(k) / 16.0, 0.0, 1.0));
    gt.push_back(g);
    est.push_back(e);
  }
  for (AlignMode mode : {AlignMode::kNone, AlignMode::kPosYaw}) {
    SCOPED_TRACE(AlignModeName(mode));
    const auto r = EvaluateTrajectories(est, gt, Options(mode));
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_NEAR(r->gt_length_m, 40.0, 1e-12);
    ASSERT_EQ(r->rpe.size(), 5u);
    for (const RpeSegment& seg : r->rpe) {
      SCOPED_TRACE(seg.length_m);
      const double expected_cm = 0.01 * seg.length_m * 100.0;
      EXPECT_EQ(seg.trans_cm.count, n - static_cast<size_t>(16 * seg.length_m));
      ASSERT_EQ(seg.trans_err_cm.size(), seg.trans_cm.count);
      ASSERT_EQ(seg.start_t_s.size(), seg.trans_cm.count);
      EXPECT_EQ(seg.start_t_s.front(), 0.0);
      for (double e : seg.trans_err_cm) EXPECT_NEAR(e, expected_cm, 1e-9);
      EXPECT_NEAR(seg.trans_cm.mean, expected_cm, 1e-9);
      EXPECT_NEAR(seg.trans_cm.median, expected_cm, 1e-9);
      EXPECT_NEAR(seg.trans_cm.rmse, expected_cm, 1e-9);
      EXPECT_LE(seg.rot_deg.max, 1e-9);
    }
  }
  // A line does not determine a full rotation.
  const auto se3 = EvaluateTrajectories(est, gt, Options(AlignMode::kSE3));
  ASSERT_FALSE(se3.ok());
  EXPECT_NE(se3.status().message().find("collinear"), std::string::npos);
}

TEST(EvalRpe, Sim3RemovesAConstantScaleErrorAndSe3DoesNot) {
  const std::vector<StampedPose> gt = MakeTrajectory(1200);
  const Sim3d T(1.05, Quat::Identity(), Vec3::Zero());
  const auto sim3 = EvaluateTrajectories(Transform(gt, T), gt, Options(AlignMode::kSim3));
  ASSERT_TRUE(sim3.ok());
  for (const RpeSegment& seg : sim3->rpe) EXPECT_LE(seg.trans_cm.max, 1e-9);
  const auto none = EvaluateTrajectories(Transform(gt, T), gt, Options(AlignMode::kNone));
  ASSERT_TRUE(none.ok());
  // |dp_gt - dp_gt / 1.05| = |dp_gt| (1 - 1/1.05) and |dp_gt| <= travelled length.
  for (const RpeSegment& seg : none->rpe) {
    EXPECT_GT(seg.trans_cm.mean, 0.0);
    EXPECT_LE(seg.trans_cm.max, (1.0 - 1.0 / 1.05) * seg.length_m * 100.0 * 1.2);
  }
}

TEST(EvalAssociation, NearestStampWithinTolerance) {
  std::vector<StampedPose> gt;
  for (int k = 0; k < 100; ++k) {
    StampedPose g;
    g.t_s = 10.0 + 0.01 * k;
    g.T_world_body = SE3d(Quat::Identity(), Vec3(k, 0, 0));  // x names the gt index
    gt.push_back(g);
  }
  auto est_at = [](double t) {
    StampedPose e;
    e.t_s = t;
    return e;
  };
  // Out of order on purpose; two have no partner within 10 ms.
  const std::vector<StampedPose> est = {est_at(10.5), est_at(10.016), est_at(9.985), est_at(10.004),
                                        est_at(11.02)};
  const auto a = AssociateByTime(est, gt, 0.01);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->num_est_input, 5u);
  EXPECT_EQ(a->num_gt_input, 100u);
  EXPECT_EQ(a->num_unmatched, 2u);
  ASSERT_EQ(a->est.size(), 3u);
  EXPECT_EQ(a->est[0].t_s, 10.004);
  EXPECT_EQ(a->gt[0].T_world_body.p().x(), 0.0);
  EXPECT_EQ(a->est[1].t_s, 10.016);
  EXPECT_EQ(a->gt[1].T_world_body.p().x(), 2.0);  // 4 ms to 10.02 beats 6 ms to 10.01
  EXPECT_EQ(a->est[2].t_s, 10.5);
  EXPECT_EQ(a->gt[2].T_world_body.p().x(), 50.0);
  EXPECT_NEAR(a->max_abs_dt_s, 0.004, 1e-9);

  const auto none = AssociateByTime(est, gt, 0.001);
  ASSERT_TRUE(none.ok());  // 10.5 still matches within 1 ms
  EXPECT_EQ(none->est.size(), 1u);
  const auto shifted = AssociateByTime({est_at(20.0), est_at(21.0)}, gt, 0.01);
  ASSERT_FALSE(shifted.ok());
  EXPECT_NE(shifted.status().message().find("none of the 2 estimate poses"), std::string::npos);
  EXPECT_FALSE(AssociateByTime({}, gt, 0.01).ok());
  EXPECT_FALSE(AssociateByTime(est, {}, 0.01).ok());
  EXPECT_FALSE(AssociateByTime(est, gt, 0.0).ok());
}

TEST(EvalAssociation, TiesGoToTheEarlierStampAndCountsReachTheReport) {
  std::vector<StampedPose> gt = MakeTrajectory(3, 0.0);
  gt[0].t_s = 0.0;
  gt[1].t_s = 0.5;
  gt[2].t_s = 1.0;
  std::vector<StampedPose> est = MakeTrajectory(1, 0.25);  // exactly between 0 and 0.5
  const auto a = AssociateByTime(est, gt, 0.25);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->gt[0].t_s, 0.0);

  // 300 estimates at 100 Hz, 3 ms after the 20 Hz ground-truth stamps.
  const std::vector<StampedPose> gt50 = MakeTrajectory(200, 1.0);  // dt 0.05 s
  est.clear();
  for (int k = 0; k < 300; ++k) {
    StampedPose p;
    p.t_s = 1.0 + 0.01 * k + 0.003;
    est.push_back(p);
  }
  EvalOptions o = Options(AlignMode::kNone);
  const auto r = EvaluateTrajectories(est, gt50, o);
  ASSERT_TRUE(r.ok());
  // Per 50 ms period the estimates sit 3, 13, 23, 33 and 43 ms after a
  // ground-truth stamp: only 3 ms and 43 ms (7 ms before the next) are within 10 ms.
  EXPECT_EQ(r->num_associated, 120u);
  EXPECT_EQ(r->num_unmatched, 180u);
  EXPECT_EQ(r->num_est, 300u);
  EXPECT_EQ(r->num_gt, 200u);
}

TEST(EvalReport, TableAndJsonCarryEveryNumber) {
  const std::vector<StampedPose> gt = MakeTrajectory(800);
  std::vector<StampedPose> est = gt;
  for (size_t i = 0; i < est.size(); ++i) {
    est[i].T_world_body.set_p(est[i].T_world_body.p() + Vec3(0.01 * std::sin(0.1 * i), 0, 0));
    est[i].cov_rotation = 1e-4 * Mat3::Identity();
    est[i].cov_position = 1e-4 * Mat3::Identity();
  }
  EvalOptions o;
  o.name = "unit-est";
  o.rpe_segments_m = {1.0, 3.0};
  const auto r = EvaluateTrajectories(est, gt, o);
  ASSERT_TRUE(r.ok());
  const std::string table = FormatReport(*r);
  EXPECT_NE(table.find("unit-est"), std::string::npos);
  EXPECT_NE(table.find("ATE pos [cm]"), std::string::npos);
  EXPECT_NE(table.find("ATE rot [deg]"), std::string::npos);
  EXPECT_NE(table.find("RPE len[m]"), std::string::npos);
  EXPECT_NE(table.find("NEES"), std::string::npos);
  EXPECT_NE(table.find("recall"), std::string::npos);
  EXPECT_NE(table.find("800 of 800"), std::string::npos);

  const nlohmann::json j = nlohmann::json::parse(ToJson(*r).dump());
  EXPECT_EQ(j["name"], "unit-est");
  EXPECT_EQ(j["align"], "posyaw");
  EXPECT_EQ(j["association"]["num_associated"], 800);
  EXPECT_DOUBLE_EQ(j["ate"]["trans_cm"]["rmse"].get<double>(), r->ate_trans_cm.rmse);
  EXPECT_DOUBLE_EQ(j["ate"]["rot_deg"]["median"].get<double>(), r->ate_rot_deg.median);
  ASSERT_EQ(j["rpe"].size(), 2u);
  EXPECT_EQ(j["rpe"][1]["length_m"], 3.0);
  EXPECT_EQ(j["rpe"][1]["samples"]["trans_cm"].size(), r->rpe[1].trans_err_cm.size());
  EXPECT_EQ(j["per_pose"]["trans_cm"].size(), 800u);
  EXPECT_EQ(j["per_pose"]["p_est_aligned_m"].size(), 800u);
  EXPECT_DOUBLE_EQ(j["nees"]["pos"]["mean"].get<double>(), r->nees.mean_pos);
  EXPECT_EQ(j["recall"].size(), 6u);
  EXPECT_EQ(j["alignment"]["T_gt_est_matrix"].size(), 4u);

  // An RPE length longer than the trajectory: count 0, statistics null.
  o.rpe_segments_m = {1000.0};
  const auto long_seg = EvaluateTrajectories(est, gt, o);
  ASSERT_TRUE(long_seg.ok());
  EXPECT_EQ(long_seg->rpe[0].trans_cm.count, 0u);
  const nlohmann::json jl = ToJson(*long_seg);
  EXPECT_TRUE(jl["rpe"][0]["trans_cm"]["mean"].is_null());
  EXPECT_NE(FormatReport(*long_seg).find("n/a"), std::string::npos);
}

TEST(EvalStats, ClosedForms) {
  const ErrorStats s = ComputeErrorStats({3.0, 1.0, 4.0, 1.0, 5.0});
  EXPECT_EQ(s.count, 5u);
  EXPECT_DOUBLE_EQ(s.mean, 2.8);
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(52.0 / 5.0));
  EXPECT_DOUBLE_EQ(ComputeErrorStats({1.0, 2.0, 3.0, 10.0}).median, 2.5);
  EXPECT_TRUE(std::isnan(ComputeErrorStats({}).mean));
  EXPECT_EQ(RecallPercent({1.0, 2.0, 3.0, 4.0}, {0.5, 2.0, 10.0}),
            (std::vector<double>{0.0, 50.0, 100.0}));
}

TEST(EvalTrajectories, RejectsNonFinitePoses) {
  std::vector<StampedPose> gt = MakeTrajectory(10);
  std::vector<StampedPose> est = gt;
  est[4].T_world_body.set_p(Vec3(NAN, 0, 0));
  const auto r = EvaluateTrajectories(est, gt, Options(AlignMode::kNone));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("non-finite"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::eval
