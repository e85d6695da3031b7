// Measurement Jacobians against central differences, in the error
// convention of state.h (right perturbation of rotations, additive rest).
#include "server/estimator/measurement.h"

#include <gtest/gtest.h>

#include <cmath>

#include "server/estimator/feature_update.h"
#include "server/estimator/slam_features.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

using testkit::NumericalJacobian;

struct Scene {
  Mat3 R = ExpSO3(Vec3(0.2, -0.4, 0.9));
  Vec3 p = Vec3(0.5, -1.0, 1.2);
  Mat3 R_ic = ExpSO3(Vec3(-1.5, 0.1, 1.4));
  Vec3 p_ic = Vec3(0.05, -0.02, 0.01);
};

Vec3 PointInFront(const Scene& s, const Vec3& p_cam) {
  return s.R * (s.R_ic * p_cam + s.p_ic) + s.p;
}

TEST(MeasurementTest, PointInCameraJacobians) {
  Scene s;
  const Vec3 pw = PointInFront(s, Vec3(0.3, -0.2, 3.0));
  PointInCameraJacobians J;
  PointInCamera(s.R, s.p, s.R_ic, s.p_ic, pw, &J);
  auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    return PointInCamera(s.R * ExpSO3(d.segment<3>(0)), s.p + d.segment<3>(3),
                         s.R_ic * ExpSO3(d.segment<3>(6)), s.p_ic + d.segment<3>(9),
                         pw + d.segment<3>(12));
  };
  const MatrixXd N = NumericalJacobian(f, Eigen::VectorXd::Zero(15));
  EXPECT_MATRIX_NEAR(N.middleCols(0, 3), J.d_theta, 1e-8);
  EXPECT_MATRIX_NEAR(N.middleCols(3, 3), J.d_p, 1e-8);
  EXPECT_MATRIX_NEAR(N.middleCols(6, 3), J.d_theta_c, 1e-8);
  EXPECT_MATRIX_NEAR(N.middleCols(9, 3), J.d_p_c, 1e-8);
  EXPECT_MATRIX_NEAR(N.middleCols(12, 3), J.d_pworld, 1e-8);
}

TEST(MeasurementTest, ProjectionJacobian) {
  const Vec3 p(0.4, -0.7, 2.5);
  Vec2 z;
  Mat23 J;
  ASSERT_TRUE(ProjectNormalized(p, &z, &J));
  auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    Vec2 zz;
    ProjectNormalized(p + d, &zz);
    return zz;
  };
  EXPECT_MATRIX_NEAR(NumericalJacobian(f, Eigen::VectorXd::Zero(3)), J, 1e-9);
  EXPECT_FALSE(ProjectNormalized(Vec3(1, 1, -1), &z));
}

TEST(MeasurementTest, AnchoredInverseDepthJacobiansAndInverse) {
  Scene s;
  const Vec3 f0(0.1, -0.2, 0.4);
  AnchoredJacobians J;
  const Vec3 pw = AnchoredToWorld(f0, s.R, s.p, s.R_ic, s.p_ic, &J);
  EXPECT_MATRIX_NEAR(WorldToAnchored(pw, s.R, s.p, s.R_ic, s.p_ic), f0, 1e-12);
  auto fn = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    return AnchoredToWorld(f0 + d.segment<3>(0), s.R * ExpSO3(d.segment<3>(3)),
                           s.p + d.segment<3>(6), s.R_ic * ExpSO3(d.segment<3>(9)),
                           s.p_ic + d.segment<3>(12));
  };
  const MatrixXd N = NumericalJacobian(fn, Eigen::VectorXd::Zero(15));
  EXPECT_MATRIX_NEAR(N.middleCols(0, 3), J.d_f, 1e-7);
  EXPECT_MATRIX_NEAR(N.middleCols(3, 3), J.d_theta_a, 1e-7);
  EXPECT_MATRIX_NEAR(N.middleCols(6, 3), J.d_p_a, 1e-7);
  EXPECT_MATRIX_NEAR(N.middleCols(9, 3), J.d_theta_c, 1e-7);
  EXPECT_MATRIX_NEAR(N.middleCols(12, 3), J.d_p_c, 1e-7);
  const Vec3 pc(0.3, 0.2, 2.0);
  auto g = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    const Vec3 q = pc + d;
    return Vec3(q.x() / q.z(), q.y() / q.z(), 1.0 / q.z());
  };
  EXPECT_MATRIX_NEAR(NumericalJacobian(g, Eigen::VectorXd::Zero(3)), InverseDepthJacobian(pc),
                     1e-8);
}

// A state with three clones, calibrated extrinsics, and a point seen by all.
State MakeState(Vec3* p_world) {
  State st;
  Scene s;
  st.R_imu_cam = s.R_ic;
  st.p_imu_cam = s.p_ic;
  Mat6 Pe = Mat6::Identity() * 1e-4;
  EXPECT_TRUE(st.Reset(ImuState{}, 0.0, Mat15::Identity() * 1e-2, true, Pe, false, 0).ok());
  for (int k = 0; k < 3; ++k) {
    Clone c;
    c.t_cam_ns = 1000 + k;
    c.R_world_imu = s.R * ExpSO3(Vec3(0.05 * k, -0.03 * k, 0.02 * k));
    c.p_world_imu = s.p + Vec3(0.2 * k, -0.1 * k, 0.05 * k);
    c.R_world_imu_fej = c.R_world_imu;
    c.p_world_imu_fej = c.p_world_imu;
    MatrixXd J = MatrixXd::Zero(6, 15);
    J.block<6, 6>(0, 0).setIdentity();
    EXPECT_TRUE(st.AddVariable(VarType::kClone, c.t_cam_ns, 6, {{VarType::kImu, 0, J}},
                               Eigen::MatrixXd::Identity(6, 6) * 1e-3)
                    .ok());
    st.clones[c.t_cam_ns] = c;
  }
  *p_world = PointInFront(s, Vec3(0.4, 0.1, 4.0));
  return st;
}

// Applies a clone/extrinsic error vector (same column order as sys.vars).
State Perturbed(const State& st, const FeatureSystem& sys, const Eigen::VectorXd& d) {
  State out = st;
  int c = 0;
  for (const StateVariable* v : sys.vars) {
    const auto seg = d.segment(c, v->size);
    if (v->type == VarType::kClone) {
      Clone& cl = out.clones.at(v->id);
      cl.R_world_imu = cl.R_world_imu * ExpSO3(seg.segment<3>(0));
      cl.p_world_imu += seg.segment<3>(3);
    } else if (v->type == VarType::kExtrinsic) {
      out.R_imu_cam = out.R_imu_cam * ExpSO3(seg.segment<3>(0));
      out.p_imu_cam += seg.segment<3>(3);
    } else if (v->type == VarType::kSlamFeature) {
      out.slam.at(v->id).f += seg.segment<3>(0);
    }
    c += v->size;
  }
  return out;
}

TEST(MeasurementTest, PointSystemJacobiansMatchNumerical) {
  Vec3 pw;
  const State st = MakeState(&pw);
  std::vector<FeatureObservation> obs;
  for (const auto& [t, c] : st.clones) {
    FeatureObservation o;
    o.t_ns = t;
    Vec2 z;
    ProjectNormalized(PointInCamera(c.R_world_imu, c.p_world_imu, st.R_imu_cam, st.p_imu_cam, pw),
                      &z);
    o.xy = z + Vec2(1e-3, -2e-3);
    obs.push_back(o);
  }
  FixedPoseObservation fixed;
  fixed.T_world_cam = SE3d(st.clones.begin()->second.R_world_imu * st.R_imu_cam,
                           st.clones.begin()->second.p_world_imu + Vec3(0.1, 0, 0));
  fixed.cov = (Mat2() << 4e-6, 1e-6, 1e-6, 2e-6).finished();
  LinearizationOptions lin;
  lin.mode = JacobianMode::kCurrent;
  lin.sigma = Vec2(1.0 / 300, 1.0 / 280);
  FeatureSystem sys;
  ASSERT_TRUE(BuildPointSystem(st, obs, {fixed}, pw, lin, &sys).ok());
  ASSERT_EQ(sys.r.size(), 8);
  ASSERT_EQ(sys.vars.size(), 4u);  // 3 clones + extrinsics
  EXPECT_EQ(sys.num_fixed_rows, 2);
  // r(true) ~= H_x dx + H_f dp: the Jacobian of -r with respect to the errors.
  auto f = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    const State s2 = Perturbed(st, sys, d.head(24));
    FeatureSystem out;
    EXPECT_TRUE(BuildPointSystem(s2, obs, {fixed}, pw + d.tail<3>(), lin, &out).ok());
    return -out.r;
  };
  const MatrixXd N = NumericalJacobian(f, Eigen::VectorXd::Zero(27));
  EXPECT_MATRIX_NEAR(N.leftCols(24), sys.H_x, 1e-6);
  EXPECT_MATRIX_NEAR(N.rightCols(3), sys.H_f, 1e-6);
  EXPECT_MATRIX_NEAR(sys.H_x.bottomRows(2), MatrixXd::Zero(2, 24), 0.0);
}

TEST(MeasurementTest, SlamObservationJacobiansMatchNumerical) {
  Vec3 pw;
  State st = MakeState(&pw);
  const int64_t anchor = 1000, seen = 1002;
  SlamFeature f;
  f.id = 7;
  f.anchor_t_ns = anchor;
  const Clone& a = st.clones.at(anchor);
  f.f = WorldToAnchored(pw, a.R_world_imu, a.p_world_imu, st.R_imu_cam, st.p_imu_cam);
  f.f_fej = f.f;
  ASSERT_TRUE(
      st.AddVariable(VarType::kSlamFeature, 7, 3, {}, Eigen::MatrixXd::Identity(3, 3) * 1e-3).ok());
  st.slam[7] = f;
  LinearizationOptions lin;
  lin.mode = JacobianMode::kCurrent;
  lin.sigma = Vec2(1.0 / 300, 1.0 / 300);
  SlamFeatures slam(SlamOptions{}, lin, TriangulationOptions{});
  FeatureSystem sys;
  ASSERT_TRUE(slam.BuildObservation(st, st.slam.at(7), seen, Vec2(0.01, 0.02), &sys));
  ASSERT_EQ(sys.vars.size(), 4u);  // clone, anchor, extrinsics, feature
  const int n = static_cast<int>(sys.H_x.cols());
  auto fn = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    const State s2 = Perturbed(st, sys, d);
    FeatureSystem out;
    EXPECT_TRUE(slam.BuildObservation(s2, s2.slam.at(7), seen, Vec2(0.01, 0.02), &out));
    return -out.r;
  };
  EXPECT_MATRIX_NEAR(NumericalJacobian(fn, Eigen::VectorXd::Zero(n)), sys.H_x, 1e-6);
  // Fixed-pose view of the SLAM feature.
  FixedPoseObservation o;
  o.T_world_cam = SE3d(a.R_world_imu * st.R_imu_cam, a.p_world_imu + Vec3(0.0, 0.1, 0.0));
  o.z = Vec2(0.1, 0.0);
  FeatureSystem fs;
  ASSERT_TRUE(slam.BuildFixedObservation(st, st.slam.at(7), o, &fs));
  auto fx = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    const State s2 = Perturbed(st, fs, d);
    FeatureSystem out;
    EXPECT_TRUE(slam.BuildFixedObservation(s2, s2.slam.at(7), o, &out));
    return -out.r;
  };
  EXPECT_MATRIX_NEAR(NumericalJacobian(fx, Eigen::VectorXd::Zero(fs.H_x.cols())), fs.H_x, 1e-6);
}

TEST(MeasurementTest, ObservabilityConstraintRemovesGaugeDirections) {
  Vec3 pw;
  State st = MakeState(&pw);
  // First estimates differ from the current estimates (as after updates).
  for (auto& [t, c] : st.clones) {
    c.p_world_imu_fej = c.p_world_imu + Vec3(0.02, -0.01, 0.005);
    c.R_world_imu_fej = c.R_world_imu * ExpSO3(Vec3(0.002, 0.001, -0.003));
  }
  std::vector<FeatureObservation> obs;
  for (const auto& [t, c] : st.clones) {
    FeatureObservation o;
    o.t_ns = t;
    ProjectNormalized(PointInCamera(c.R_world_imu, c.p_world_imu, st.R_imu_cam, st.p_imu_cam, pw),
                      &o.xy);
    obs.push_back(o);
  }
  LinearizationOptions lin;
  lin.mode = JacobianMode::kObservabilityConstrained;
  FeatureSystem sys;
  ASSERT_TRUE(BuildPointSystem(st, obs, {}, pw, lin, &sys).ok());
  NullspaceProject(&sys.H_f, &sys.H_x, &sys.r);
  const MatrixXd before = sys.H_x;
  EnforceGaugeNullspace(st, sys.vars, lin, &sys.H_x);
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(sys.H_x.cols(), 4);
  int c = 0;
  for (const StateVariable* v : sys.vars) {
    if (v->type == VarType::kClone) {
      const Clone& cl = st.clones.at(v->id);
      N.block<3, 3>(c + 3, 0).setIdentity();
      N.block<3, 1>(c, 3) = cl.R_world_imu_fej.transpose() * Vec3::UnitZ();
      N.block<3, 1>(c + 3, 3) = -Skew(cl.p_world_imu_fej) * Vec3::UnitZ();
    }
    c += v->size;
  }
  EXPECT_GT((before * N).norm(), 1e-6);  // the current-estimate Jacobian leaks into yaw
  EXPECT_MATRIX_NEAR(sys.H_x * N, Eigen::MatrixXd::Zero(sys.H_x.rows(), 4), 1e-10);
  EXPECT_LT((sys.H_x - before).norm(), 0.05 * before.norm());  // a small change
}

}  // namespace
}  // namespace nerfvins::estimator

namespace nerfvins::estimator {
namespace {

TEST(MeasurementTest, RandomWalkTrackNoiseIsWhitened) {
  Vec3 pw;
  const State st = MakeState(&pw);
  std::vector<FeatureObservation> obs;
  for (const auto& [t, c] : st.clones) {
    FeatureObservation o;
    o.t_ns = t;
    ProjectNormalized(PointInCamera(c.R_world_imu, c.p_world_imu, st.R_imu_cam, st.p_imu_cam, pw),
                      &o.xy);
    o.xy += Vec2(1e-3 * static_cast<double>(t % 3), -1e-3);
    obs.push_back(o);
  }
  LinearizationOptions white, drift;
  white.mode = drift.mode = JacobianMode::kCurrent;
  white.sigma = drift.sigma = Vec2(0.002, 0.003);
  drift.drift_sigma = Vec2(0.004, 0.001);
  FeatureSystem a, b;
  ASSERT_TRUE(BuildPointSystem(st, obs, {}, pw, white, &a).ok());
  ASSERT_TRUE(BuildPointSystem(st, obs, {}, pw, drift, &b).ok());
  // Undo the white whitening to get the raw system, then apply the expected
  // covariance per axis: b = L^-1 raw with L L^T = s^2 I + q min(i, j).
  const int n = 3;
  for (int axis = 0; axis < 2; ++axis) {
    Eigen::MatrixXd C(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        C(i, j) = (i == j ? std::pow(white.sigma[axis], 2) : 0.0) +
                  std::pow(drift.drift_sigma[axis], 2) * std::min(i, j);
    Eigen::MatrixXd raw(n, a.H_x.cols() + 4), got(n, a.H_x.cols() + 4);
    for (int k = 0; k < n; ++k) {
      raw.row(k) << a.H_x.row(2 * k + axis), a.H_f.row(2 * k + axis), a.r[2 * k + axis];
      got.row(k) << b.H_x.row(2 * k + axis), b.H_f.row(2 * k + axis), b.r[2 * k + axis];
    }
    raw *= white.sigma[axis];
    const Eigen::MatrixXd L = C.llt().matrixL();
    EXPECT_MATRIX_NEAR(L * got, raw, 1e-9);
  }
}

}  // namespace
}  // namespace nerfvins::estimator

namespace nerfvins::estimator {
namespace {

// Re-anchoring maps f (anchored at clone A) to f' (anchored at clone B) with
// the covariance transform J P J^T, J = d f' / d (f, A, B, extrinsics).
TEST(MeasurementTest, ReanchoringMovesTheFeatureAndItsCovariance) {
  Vec3 pw;
  State st = MakeState(&pw);
  const int64_t A = 1000, B = 1002;
  SlamFeature f;
  f.id = 5;
  f.anchor_t_ns = A;
  const Clone& ca = st.clones.at(A);
  f.f = WorldToAnchored(pw, ca.R_world_imu, ca.p_world_imu, st.R_imu_cam, st.p_imu_cam);
  f.f_fej = f.f;
  ASSERT_TRUE(st.AddVariable(VarType::kSlamFeature, 5, 3,
                             {{VarType::kClone, A, Eigen::MatrixXd::Random(3, 6) * 0.01}},
                             Eigen::MatrixXd::Identity(3, 3) * 1e-4)
                  .ok());
  st.slam[5] = f;
  const State before = st;
  SlamFeatures slam(SlamOptions{}, LinearizationOptions{}, TriangulationOptions{});
  SlamStats stats;
  ASSERT_TRUE(slam.Reanchor(&st, A, B, &stats).ok());
  EXPECT_EQ(stats.reanchored, 1);
  const SlamFeature& g = st.slam.at(5);
  EXPECT_EQ(g.anchor_t_ns, B);
  // Same world point.
  EXPECT_MATRIX_NEAR(SlamFeatures::WorldPoint(st, g, false), pw, 1e-9);
  // Covariance: numerical Jacobian of f' over (f, clone A, clone B, extrinsics).
  std::vector<const StateVariable*> vars = {
      before.Find(VarType::kSlamFeature, 5), before.Find(VarType::kClone, A),
      before.Find(VarType::kClone, B), before.Find(VarType::kExtrinsic)};
  auto fn = [&](const Eigen::VectorXd& d) -> Eigen::VectorXd {
    const Vec3 ff = f.f + d.segment<3>(0);
    const Clone& a = before.clones.at(A);
    const Clone& b = before.clones.at(B);
    const Mat3 Ric = before.R_imu_cam * ExpSO3(d.segment<3>(15));
    const Vec3 pic = before.p_imu_cam + d.segment<3>(18);
    const Vec3 p = AnchoredToWorld(ff, a.R_world_imu * ExpSO3(d.segment<3>(3)),
                                   a.p_world_imu + d.segment<3>(6), Ric, pic);
    return WorldToAnchored(p, b.R_world_imu * ExpSO3(d.segment<3>(9)),
                           b.p_world_imu + d.segment<3>(12), Ric, pic);
  };
  const Eigen::MatrixXd J = testkit::NumericalJacobian(fn, Eigen::VectorXd::Zero(21), 1e-7);
  const Eigen::MatrixXd Pv = before.MarginalCovariance(vars);
  const Eigen::MatrixXd expected = J * Pv * J.transpose();
  const StateVariable* vf = st.Find(VarType::kSlamFeature, 5);
  EXPECT_MATRIX_NEAR(st.P().block(vf->offset, vf->offset, 3, 3), expected, 1e-9);
  // Cross-covariance with clone B: J P_{vars, B}.
  const StateVariable* vb = st.Find(VarType::kClone, B);
  Eigen::MatrixXd PvB(21, 6);
  int r = 0;
  for (const StateVariable* v : vars) {
    PvB.middleRows(r, v->size) = before.P().block(v->offset, vb->offset, v->size, 6);
    r += v->size;
  }
  EXPECT_MATRIX_NEAR(st.P().block(vf->offset, vb->offset, 3, 6), J * PvB, 1e-9);
}

TEST(MeasurementTest, SlamDriftNoiseInflatesOnlyTheBearings) {
  Vec3 pw;
  State st = MakeState(&pw);
  const int64_t A = 1000;
  for (FeatureId id : {FeatureId(5), FeatureId(6)}) {
    SlamFeature f;
    f.id = id;
    f.anchor_t_ns = A;
    const Clone& ca = st.clones.at(A);
    f.f = WorldToAnchored(pw, ca.R_world_imu, ca.p_world_imu, st.R_imu_cam, st.p_imu_cam);
    f.f_fej = f.f;
    ASSERT_TRUE(st.AddVariable(VarType::kSlamFeature, static_cast<int64_t>(id), 3,
                               {{VarType::kClone, A, Eigen::MatrixXd::Random(3, 6) * 0.01}},
                               Eigen::MatrixXd::Identity(3, 3) * 1e-4)
                    .ok());
    st.slam[id] = f;
  }
  const Eigen::MatrixXd before = st.P();
  const Vec2 focal(400.0, 500.0);
  // Off (the default): nothing changes.
  SlamFeatures off(SlamOptions{}, LinearizationOptions{}, TriangulationOptions{});
  off.AddDriftNoise(&st, focal);
  EXPECT_MATRIX_NEAR(st.P(), before, 0.0);
  // On: (drift / f)^2 on the two bearing entries of every feature, nothing else.
  SlamOptions o;
  o.pixel_drift_sigma = 0.2;
  SlamFeatures slam(o, LinearizationOptions{}, TriangulationOptions{});
  slam.AddDriftNoise(&st, focal);
  Eigen::MatrixXd expected = before;
  for (FeatureId id : {FeatureId(5), FeatureId(6)}) {
    const StateVariable* v = st.Find(VarType::kSlamFeature, static_cast<int64_t>(id));
    ASSERT_NE(v, nullptr);
    expected(v->offset, v->offset) += std::pow(0.2 / 400.0, 2);
    expected(v->offset + 1, v->offset + 1) += std::pow(0.2 / 500.0, 2);
  }
  EXPECT_MATRIX_NEAR(st.P(), expected, 1e-18);
  SlamOptions bad;
  bad.pixel_drift_sigma = -1;
  const Status s = bad.Validate();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("slam.pixel_drift_sigma"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace nerfvins::estimator
