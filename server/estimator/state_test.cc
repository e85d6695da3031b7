#include "server/estimator/state.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

MatrixXd RandomSpd(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> d(0, 1);
  MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = d(rng);
  return A * A.transpose() / n + 0.1 * MatrixXd::Identity(n, n);
}

State MakeState() {
  State s;
  ImuState x;
  Mat15 P = RandomSpd(15, 1);
  EXPECT_TRUE(s.Reset(x, 0.0, P, false, Mat6::Identity(), false, 1.0).ok());
  return s;
}

TEST(StateTest, AddVariableAppendsJacobianCovariance) {
  State s = MakeState();
  MatrixXd J = MatrixXd::Zero(6, 15);
  J.block<3, 3>(0, 0).setIdentity();
  J.block<3, 3>(3, 3).setIdentity();
  const MatrixXd P0 = s.P();
  ASSERT_TRUE(
      s.AddVariable(VarType::kClone, 100, 6, {{VarType::kImu, 0, J}}, MatrixXd::Zero(6, 6)).ok());
  ASSERT_EQ(s.dim(), 21);
  const StateVariable* v = s.Find(VarType::kClone, 100);
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->offset, 15);
  EXPECT_MATRIX_NEAR(s.P().block(15, 15, 6, 6), P0.topLeftCorner(6, 6), 1e-14);
  EXPECT_MATRIX_NEAR(s.P().block(15, 0, 6, 15), P0.topRows(6), 1e-14);
  EXPECT_MATRIX_NEAR(s.P(), s.P().transpose(), 0.0);
  // Duplicate id and wrong sizes are errors.
  EXPECT_FALSE(
      s.AddVariable(VarType::kClone, 100, 6, {{VarType::kImu, 0, J}}, MatrixXd::Zero(6, 6)).ok());
  EXPECT_FALSE(s.AddVariable(VarType::kClone, 101, 6, {{VarType::kImu, 0, MatrixXd::Zero(6, 14)}},
                             MatrixXd::Zero(6, 6))
                   .ok());
  EXPECT_FALSE(s.AddVariable(VarType::kClone, 102, 6, {{VarType::kClone, 7, MatrixXd::Zero(6, 6)}},
                             MatrixXd::Zero(6, 6))
                   .ok());
}

TEST(StateTest, RemoveVariableShiftsOffsets) {
  State s = MakeState();
  MatrixXd J = MatrixXd::Random(6, 15);
  ASSERT_TRUE(
      s.AddVariable(VarType::kClone, 1, 6, {{VarType::kImu, 0, J}}, MatrixXd::Identity(6, 6)).ok());
  ASSERT_TRUE(
      s.AddVariable(VarType::kClone, 2, 6, {{VarType::kImu, 0, J}}, 2 * MatrixXd::Identity(6, 6))
          .ok());
  ASSERT_TRUE(s.AddVariable(VarType::kSlamFeature, 9, 3,
                            {{VarType::kClone, 2, MatrixXd::Random(3, 6)}},
                            MatrixXd::Identity(3, 3))
                  .ok());
  const MatrixXd P = s.P();
  ASSERT_TRUE(s.RemoveVariable(VarType::kClone, 1).ok());
  EXPECT_EQ(s.dim(), 24);
  EXPECT_EQ(s.Find(VarType::kClone, 2)->offset, 15);
  EXPECT_EQ(s.Find(VarType::kSlamFeature, 9)->offset, 21);
  // Remaining blocks are the old ones.
  std::vector<int> keep;
  for (int i = 0; i < 15; ++i) keep.push_back(i);
  for (int i = 21; i < 30; ++i) keep.push_back(i);
  for (size_t a = 0; a < keep.size(); ++a)
    for (size_t b = 0; b < keep.size(); ++b) EXPECT_EQ(s.P()(a, b), P(keep[a], keep[b]));
  EXPECT_FALSE(s.RemoveVariable(VarType::kClone, 1).ok());
  EXPECT_FALSE(s.RemoveVariable(VarType::kImu, 0).ok());
}

TEST(StateTest, EkfUpdateMatchesDenseFormula) {
  State s = MakeState();
  ASSERT_TRUE(s.AddVariable(VarType::kClone, 5, 6, {{VarType::kImu, 0, MatrixXd::Random(6, 15)}},
                            MatrixXd::Identity(6, 6))
                  .ok());
  ASSERT_TRUE(s.AddVariable(VarType::kClone, 6, 6, {{VarType::kImu, 0, MatrixXd::Random(6, 15)}},
                            MatrixXd::Identity(6, 6))
                  .ok());
  const MatrixXd P = s.P();
  // Measurement on clone 6 and the IMU, in that column order.
  const MatrixXd Hsub = MatrixXd::Random(4, 21);
  const VectorXd r = VectorXd::Random(4);
  const MatrixXd R = 0.3 * MatrixXd::Identity(4, 4);
  MatrixXd Hfull = MatrixXd::Zero(4, s.dim());
  Hfull.middleCols(s.Find(VarType::kClone, 6)->offset, 6) = Hsub.leftCols(6);
  Hfull.leftCols(15) = Hsub.rightCols(15);
  const MatrixXd S = Hfull * P * Hfull.transpose() + R;
  const MatrixXd K = P * Hfull.transpose() * S.inverse();
  const MatrixXd P_expected = P - K * S * K.transpose();
  const VectorXd dx = K * r;
  const Vec3 p0 = s.imu.p_world_imu;
  ASSERT_TRUE(s.EkfUpdate({s.Find(VarType::kClone, 6), &s.imu_var()}, Hsub, r, R).ok());
  EXPECT_MATRIX_NEAR(s.P(), P_expected, 1e-10);
  EXPECT_MATRIX_NEAR(s.P(), s.P().transpose(), 0.0);
  EXPECT_MATRIX_NEAR(s.imu.p_world_imu - p0, dx.segment<3>(3), 1e-12);
  // The projected covariance helper agrees.
  EXPECT_MATRIX_NEAR(s.ProjectCovariance({s.Find(VarType::kClone, 6), &s.imu_var()}, Hsub),
                     Hfull * s.P() * Hfull.transpose(), 1e-10);
}

TEST(StateTest, EkfUpdateRejectsNonFiniteInput) {
  State s = MakeState();
  const MatrixXd P = s.P();
  MatrixXd H = MatrixXd::Identity(3, 15);
  VectorXd r = VectorXd::Zero(3);
  r[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(s.EkfUpdateIsotropic({&s.imu_var()}, H, r, 1.0).ok());
  EXPECT_MATRIX_NEAR(s.P(), P, 0.0);
}

TEST(StateTest, TransformVariableIsALinearMap) {
  State s = MakeState();
  ASSERT_TRUE(s.AddVariable(VarType::kClone, 1, 6, {{VarType::kImu, 0, MatrixXd::Random(6, 15)}},
                            MatrixXd::Identity(6, 6))
                  .ok());
  ASSERT_TRUE(s.AddVariable(VarType::kSlamFeature, 3, 3,
                            {{VarType::kClone, 1, MatrixXd::Random(3, 6)}},
                            MatrixXd::Identity(3, 3))
                  .ok());
  const MatrixXd P = s.P();
  const MatrixXd Jf = MatrixXd::Random(3, 3), Jc = MatrixXd::Random(3, 6);
  ASSERT_TRUE(s.TransformVariable(VarType::kSlamFeature, 3,
                                  {{VarType::kSlamFeature, 3, Jf}, {VarType::kClone, 1, Jc}})
                  .ok());
  MatrixXd T = MatrixXd::Identity(s.dim(), s.dim());
  T.block(21, 21, 3, 3) = Jf;
  T.block(21, 15, 3, 6) = Jc;
  EXPECT_MATRIX_NEAR(s.P(), T * P * T.transpose(), 1e-12);
}

TEST(StateTest, BoxplusFollowsTheConvention) {
  State s = MakeState();
  s.imu.R_world_imu = ExpSO3(Vec3(0.1, 0.2, 0.3));
  const Mat3 R0 = s.imu.R_world_imu;
  VectorXd dx = VectorXd::Zero(15);
  dx.segment<3>(0) = Vec3(0.01, -0.02, 0.03);
  dx.segment<3>(3) = Vec3(1, 2, 3);
  s.Boxplus(dx);
  EXPECT_MATRIX_NEAR(s.imu.R_world_imu, R0 * ExpSO3(Vec3(0.01, -0.02, 0.03)), 1e-12);
  EXPECT_MATRIX_NEAR(s.imu.p_world_imu, Vec3(1, 2, 3), 0.0);
}

}  // namespace
}  // namespace nerfvins::estimator

namespace nerfvins::estimator {
namespace {

TEST(StateTest, BatchAddAndRemoveEqualOneByOne) {
  State a = MakeState();
  ASSERT_TRUE(a.AddVariable(VarType::kClone, 1, 6, {{VarType::kImu, 0, MatrixXd::Random(6, 15)}},
                            MatrixXd::Identity(6, 6))
                  .ok());
  State b = a;
  const MatrixXd J1 = MatrixXd::Random(3, 6), J2 = MatrixXd::Random(3, 6),
                 J3 = MatrixXd::Random(3, 15);
  ASSERT_TRUE(a.AddVariable(VarType::kSlamFeature, 10, 3, {{VarType::kClone, 1, J1}},
                            MatrixXd::Identity(3, 3))
                  .ok());
  ASSERT_TRUE(a.AddVariable(VarType::kSlamFeature, 11, 3,
                            {{VarType::kClone, 1, J2}, {VarType::kImu, 0, J3}},
                            2 * MatrixXd::Identity(3, 3))
                  .ok());
  std::vector<State::NewVariable> nv(2);
  nv[0] = {VarType::kSlamFeature, 10, 3, {{VarType::kClone, 1, J1}}, MatrixXd::Identity(3, 3)};
  nv[1] = {VarType::kSlamFeature,
           11,
           3,
           {{VarType::kClone, 1, J2}, {VarType::kImu, 0, J3}},
           2 * MatrixXd::Identity(3, 3)};
  ASSERT_TRUE(b.AddVariables(nv).ok());
  EXPECT_MATRIX_NEAR(a.P(), b.P(), 1e-12);
  ASSERT_TRUE(a.RemoveVariable(VarType::kSlamFeature, 10).ok());
  ASSERT_TRUE(a.RemoveVariable(VarType::kClone, 1).ok());
  ASSERT_TRUE(b.RemoveVariables({{VarType::kClone, 1}, {VarType::kSlamFeature, 10}}).ok());
  EXPECT_MATRIX_NEAR(a.P(), b.P(), 0.0);
  EXPECT_EQ(b.Find(VarType::kSlamFeature, 11)->offset, 15);
  EXPECT_FALSE(b.RemoveVariables({{VarType::kClone, 1}, {VarType::kClone, 2}}).ok());
}

}  // namespace
}  // namespace nerfvins::estimator
