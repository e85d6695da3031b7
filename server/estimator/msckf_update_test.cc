// The MSCKF track update's per-view gate: a bad fixed-pose (map) view is left
// out of a track instead of rejecting the whole track (issue 13).
#include "server/estimator/msckf_update.h"

#include <gtest/gtest.h>

#include <vector>

namespace nerfvins::estimator {
namespace {

constexpr double kFocal = 400.0;  // px, for the pixel sigmas below

// Four clones 10 cm apart along x, camera = IMU, and a point 3 m ahead.
class MsckfTrackTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Clones known to ~1 mrad / 1 mm: small against the 8-12 px errors below.
    ASSERT_TRUE(
        state_.Reset(ImuState{}, 0.0, Mat15::Identity() * 1e-6, false, Mat6::Identity(), false, 0)
            .ok());
    for (int k = 0; k < 4; ++k) {
      Clone c;
      c.t_cam_ns = 1000 + k;
      c.p_world_imu = Vec3(0.1 * k, 0.0, 0.0);
      c.p_world_imu_fej = c.p_world_imu;
      MatrixXd J = MatrixXd::Zero(6, 15);
      J.block<6, 6>(0, 0).setIdentity();
      ASSERT_TRUE(state_
                      .AddVariable(VarType::kClone, c.t_cam_ns, 6, {{VarType::kImu, 0, J}},
                                   MatrixXd::Identity(6, 6) * 1e-6)
                      .ok());
      state_.clones[c.t_cam_ns] = c;
      FeatureObservation o;
      o.t_ns = c.t_cam_ns;
      o.xy = Project(p_world_ - c.p_world_imu);
      track_.observations.push_back(o);
    }
    track_.id = 5;
    options_.pixel_sigma = 1.0;
    lin_.sigma = Vec2::Constant(1.0 / kFocal);
  }

  static Vec2 Project(const Vec3& p_cam) { return p_cam.head<2>() / p_cam.z(); }

  // A view from a camera at p (identity rotation), exact, 1.5 px noise.
  FixedPoseObservation View(const Vec3& p, const Vec2& error = Vec2::Zero()) const {
    FixedPoseObservation v;
    v.T_world_cam = SE3d::Translation(p);
    v.z = Project(p_world_ - p) + error;
    v.cov = Mat2::Identity() * std::pow(1.5 / kFocal, 2);
    return v;
  }

  State state_;
  FeatureTrack track_;
  Vec3 p_world_ = Vec3(0.2, 0.1, 3.0);
  MsckfOptions options_;
  LinearizationOptions lin_;
};

TEST_F(MsckfTrackTest, ConsistentViewsAreAllUsed) {
  MsckfUpdater u(options_, lin_);
  FeatureSystem sys;
  Vec3 p;
  MsckfStats st;
  ASSERT_TRUE(
      u.ProcessTrack(state_, track_, {View({-0.1, 0.05, 0}), View({0.5, 0, 0})}, &sys, &p, &st));
  EXPECT_EQ(st.fixed_views_rejected, 0);
  EXPECT_EQ(st.fixed_rows, 4);
  EXPECT_LT((p - p_world_).norm(), 1e-6);
}

TEST_F(MsckfTrackTest, OneBadViewIsLeftOutAndTheTrackIsUsed) {
  MsckfUpdater u(options_, lin_);
  // 12 px and 8 px off: a wrong match in one render.
  const std::vector<FixedPoseObservation> views = {
      View({-0.1, 0.05, 0}), View({0.2, -0.05, 0}, Vec2(0.03, -0.02)), View({0.5, 0, 0})};
  FeatureSystem sys;
  Vec3 p;
  MsckfStats st;
  ASSERT_TRUE(u.ProcessTrack(state_, track_, views, &sys, &p, &st))
      << "chi2 rejected " << st.chi2_rejected;
  EXPECT_EQ(st.fixed_views_rejected, 1);
  EXPECT_EQ(st.fixed_rows, 4) << "the two good views";
  EXPECT_EQ(st.chi2_rejected, 0);
  EXPECT_LT((p - p_world_).norm(), 1e-6) << "triangulated without the bad view";
  // The same views through Update: one track used, one view left out.
  MsckfStats su;
  FixedObservationMap fixed{{track_.id, views}};
  State s = state_;
  ASSERT_TRUE(u.Update(&s, {track_}, &fixed, &su).ok());
  EXPECT_EQ(su.used, 1);
  EXPECT_EQ(su.fixed_views_rejected, 1);
  // Without the gate the one bad view rejects the whole track.
  MsckfOptions no_gate = options_;
  no_gate.per_view_gate = false;
  MsckfStats sn;
  EXPECT_FALSE(MsckfUpdater(no_gate, lin_).ProcessTrack(state_, track_, views, &sys, &p, &sn));
  EXPECT_EQ(sn.chi2_rejected, 1);
}

TEST_F(MsckfTrackTest, ALongTrackSurvivesWhenEveryViewIsBad) {
  MsckfUpdater u(options_, lin_);
  FeatureSystem sys;
  Vec3 p;
  MsckfStats st;
  ASSERT_TRUE(
      u.ProcessTrack(state_, track_,
                     {View({-0.1, 0.05, 0}, Vec2(0.03, 0.0)), View({0.5, 0, 0}, Vec2(-0.02, 0.04))},
                     &sys, &p, &st));
  EXPECT_EQ(st.fixed_views_rejected, 2);
  EXPECT_EQ(st.fixed_rows, 0);
}

TEST_F(MsckfTrackTest, AShortTrackWithOnlyABadViewIsRejected) {
  MsckfUpdater u(options_, lin_);
  FeatureTrack one = track_;
  one.observations.resize(1);
  FeatureSystem sys;
  Vec3 p;
  MsckfStats st;
  EXPECT_FALSE(u.ProcessTrack(state_, one, {View({0.3, 0.0, 0}, Vec2(0.0, 0.03))}, &sys, &p, &st));
  EXPECT_EQ(st.chi2_rejected, 1);
  EXPECT_EQ(st.fixed_views_rejected, 0) << "counted only for tracks that are used";
  // The same single view, exact: used.
  MsckfStats ok;
  EXPECT_TRUE(u.ProcessTrack(state_, one, {View({0.3, 0.0, 0})}, &sys, &p, &ok));
}

TEST_F(MsckfTrackTest, TheLiveNoiseOverrideWeighsTheCloneRows) {
  MsckfUpdater u(options_, lin_);
  FeatureTrack one = track_;
  one.observations.resize(1);
  // 5 px off in the live image, across the epipolar line (the baseline is
  // along x): d^2 ~ 25 / (1 + 1.5^2 + pose) ~ 7 > chi2_0.95(1) = 3.84 with
  // the 1 px clone noise of `lin_`, ~ 25 / (3^2 + 1.5^2 + pose) ~ 2 with a
  // 3 px keypoint.
  one.observations[0].xy += Vec2(0.0, 5.0 / kFocal);
  const std::vector<FixedPoseObservation> views = {View({0.3, 0.0, 0})};
  FeatureSystem sys;
  Vec3 p;
  MsckfStats st;
  EXPECT_FALSE(u.ProcessTrack(state_, one, views, &sys, &p, &st));
  LinearizationOptions keypoint = lin_;
  keypoint.sigma = Vec2::Constant(3.0 / kFocal);
  MsckfStats st2;
  EXPECT_TRUE(u.ProcessTrack(state_, one, views, &sys, &p, &st2, &keypoint));
}

}  // namespace
}  // namespace nerfvins::estimator
