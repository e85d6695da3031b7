// Nullspace projection and measurement compression.
#include "server/estimator/feature_update.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

MatrixXd Random(int r, int c, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> d(0, 1);
  MatrixXd M(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) M(i, j) = d(rng);
  return M;
}

TEST(NullspaceTest, ProjectedSystemIsOrthogonalToFeatureAndKeepsInformation) {
  const int m = 16, n = 24;
  MatrixXd Hf = Random(m, 3, 1);
  MatrixXd Hx = Random(m, n, 2);
  VectorXd r = Random(m, 1, 3);
  const MatrixXd Hf0 = Hf, Hx0 = Hx;
  const VectorXd r0 = r;
  NullspaceProject(&Hf, &Hx, &r);
  ASSERT_EQ(Hx.rows(), m - 3);
  ASSERT_EQ(r.size(), m - 3);
  // The projection is Q2^T with orthonormal rows that annihilate H_f: recover
  // Q2^T = Hx Hx0^+ is not needed; check with the full QR instead.
  Eigen::HouseholderQR<MatrixXd> qr(Hf0);
  const MatrixXd Q = qr.householderQ();
  const MatrixXd Q2 = Q.rightCols(m - 3);
  EXPECT_MATRIX_NEAR(Q2.transpose() * Hf0, MatrixXd::Zero(m - 3, 3), 1e-12);
  EXPECT_MATRIX_NEAR(Hx, Q2.transpose() * Hx0, 1e-12);
  EXPECT_MATRIX_NEAR(r, Q2.transpose() * r0, 1e-12);
  // Information about x from the full system (unit noise) with the feature
  // marginalized (no prior on it): the Schur complement
  //   I = Hx^T Hx - Hx^T Hf (Hf^T Hf)^-1 Hf^T Hx
  // equals that of the projected rows; likewise the information vector.
  const MatrixXd HtH = Hf0.transpose() * Hf0;
  const MatrixXd I_full =
      Hx0.transpose() * Hx0 - Hx0.transpose() * Hf0 * HtH.ldlt().solve(Hf0.transpose() * Hx0);
  const VectorXd b_full =
      Hx0.transpose() * r0 - Hx0.transpose() * Hf0 * HtH.ldlt().solve(Hf0.transpose() * r0);
  EXPECT_MATRIX_NEAR(Hx.transpose() * Hx, I_full, 1e-10);
  EXPECT_MATRIX_NEAR(Hx.transpose() * r, b_full, 1e-10);
}

TEST(CompressionTest, CompressedUpdateEqualsFullUpdate) {
  const int m = 40, n = 12;
  MatrixXd H = Random(m, n, 4);
  VectorXd r = Random(m, 1, 5);
  MatrixXd Hc = H;
  VectorXd rc = r;
  CompressMeasurements(&Hc, &rc);
  ASSERT_EQ(Hc.rows(), n);
  // Same information and information vector.
  EXPECT_MATRIX_NEAR(Hc.transpose() * Hc, H.transpose() * H, 1e-10);
  EXPECT_MATRIX_NEAR(Hc.transpose() * rc, H.transpose() * r, 1e-10);
  // Fewer rows than columns: unchanged.
  MatrixXd Hs = Random(5, n, 6);
  VectorXd rs = Random(5, 1, 7);
  const MatrixXd Hs0 = Hs;
  CompressMeasurements(&Hs, &rs);
  EXPECT_MATRIX_NEAR(Hs, Hs0, 0.0);
}

TEST(CompressionTest, EkfUpdateWithCompressedRowsMatches) {
  State a;
  MatrixXd A = Random(15, 15, 8);
  Mat15 P = A * A.transpose() / 15 + Mat15::Identity() * 0.1;
  ASSERT_TRUE(a.Reset(ImuState{}, 0, P, false, Mat6::Identity(), false, 0).ok());
  State b = a;
  MatrixXd H = Random(30, 15, 9);
  VectorXd r = Random(30, 1, 10) * 0.01;
  ASSERT_TRUE(a.EkfUpdateIsotropic({&a.imu_var()}, H, r, 1.0).ok());
  CompressMeasurements(&H, &r);
  ASSERT_TRUE(b.EkfUpdateIsotropic({&b.imu_var()}, H, r, 1.0).ok());
  EXPECT_MATRIX_NEAR(a.P(), b.P(), 1e-10);
  EXPECT_MATRIX_NEAR(a.imu.p_world_imu, b.imu.p_world_imu, 1e-12);
  EXPECT_MATRIX_NEAR(a.imu.bias_accel, b.imu.bias_accel, 1e-12);
}

TEST(StackTest, StackedSystemPlacesBlocksByVariable) {
  State s;
  ASSERT_TRUE(s.Reset(ImuState{}, 0, Mat15::Identity(), false, Mat6::Identity(), false, 0).ok());
  for (int64_t t : {10, 20}) {
    ASSERT_TRUE(s.AddVariable(VarType::kClone, t, 6, {}, MatrixXd::Identity(6, 6)).ok());
  }
  FeatureSystem f1, f2;
  f1.vars = {s.Find(VarType::kClone, 20)};
  f1.H_x = MatrixXd::Constant(1, 6, 2.0);
  f1.r = VectorXd::Constant(1, 1.0);
  f2.vars = {s.Find(VarType::kClone, 20), s.Find(VarType::kClone, 10)};
  f2.H_x = MatrixXd::Zero(1, 12);
  f2.H_x.leftCols(6).setConstant(3.0);
  f2.H_x.rightCols(6).setConstant(5.0);
  f2.r = VectorXd::Constant(1, -1.0);
  const StackedSystem st = StackSystems({f1, f2});
  ASSERT_EQ(st.vars.size(), 2u);
  EXPECT_EQ(st.vars[0]->id, 10);  // ordered by state offset
  EXPECT_MATRIX_NEAR(
      st.H.row(0),
      (Eigen::RowVectorXd(12) << Eigen::RowVectorXd::Zero(6), Eigen::RowVectorXd::Constant(6, 2.0))
          .finished(),
      0.0);
  EXPECT_MATRIX_NEAR(st.H.row(1),
                     (Eigen::RowVectorXd(12) << Eigen::RowVectorXd::Constant(6, 5.0),
                      Eigen::RowVectorXd::Constant(6, 3.0))
                         .finished(),
                     0.0);
}

}  // namespace
}  // namespace nerfvins::estimator

namespace nerfvins::estimator {
namespace {

TEST(SparseUpdateTest, EqualsTheStackedDenseUpdate) {
  State a;
  MatrixXd A = Random(15, 15, 21);
  Mat15 P = A * A.transpose() / 15 + Mat15::Identity() * 0.1;
  ASSERT_TRUE(a.Reset(ImuState{}, 0, P, false, Mat6::Identity(), false, 0).ok());
  for (int64_t t : {1, 2, 3}) {
    ASSERT_TRUE(a.AddVariable(VarType::kClone, t, 6,
                              {{VarType::kImu, 0, Random(6, 15, 30 + t) * 0.3}},
                              MatrixXd::Identity(6, 6) * 0.2)
                    .ok());
  }
  State b = a;
  std::vector<FeatureSystem> sa, sb;
  for (int k = 0; k < 3; ++k) {
    for (State* s : {&a, &b}) {
      FeatureSystem f;
      f.vars = {s->Find(VarType::kClone, 1 + k), s->Find(VarType::kClone, 1 + (k + 1) % 3)};
      f.H_x = Random(2, 12, 40 + k);
      f.r = Random(2, 1, 50 + k) * 0.1;
      (s == &a ? sa : sb).push_back(f);
    }
  }
  ASSERT_TRUE(EkfUpdateSparse(&a, sa).ok());
  StackedSystem st = StackSystems(sb);
  ASSERT_TRUE(b.EkfUpdateIsotropic(st.vars, st.H, st.r, 1.0).ok());
  EXPECT_MATRIX_NEAR(a.P(), b.P(), 1e-12);
  EXPECT_MATRIX_NEAR(a.imu.p_world_imu, b.imu.p_world_imu, 1e-12);
  EXPECT_MATRIX_NEAR(a.imu.bias_gyro, b.imu.bias_gyro, 1e-12);
}

}  // namespace
}  // namespace nerfvins::estimator
