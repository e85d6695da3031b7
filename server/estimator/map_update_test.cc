// The map update's measurement models (map_update.h): the bearing model and
// its Jacobians, the eq. 9 noise, the track association and the modelling of
// the map worker's matches.
#include "server/estimator/map_update.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

using Eigen::VectorXd;

SE3d RenderPose() { return SE3d(ExpQuat(Vec3(0.2, -0.35, 0.5)), Vec3(0.4, -1.2, 0.7)); }

Vec3 PointInFront(const SE3d& T_world_cam, const Vec3& p_cam) { return T_world_cam * p_cam; }

TEST(MapBearingModelTest, JacobiansMatchCentralDifferences) {
  const SE3d T = RenderPose();
  const Vec3 p = PointInFront(T, Vec3(0.3, -0.2, 2.5));
  Vec2 z;
  Mat23 d_p, d_theta, d_pos;
  ASSERT_TRUE(MapBearingModel(T, p, &z, &d_p, &d_theta, &d_pos));
  EXPECT_MATRIX_NEAR(z, Vec2(0.3 / 2.5, -0.2 / 2.5), 1e-12);

  auto bearing = [](const SE3d& T_wr, const Vec3& pw) {
    Vec2 h;
    EXPECT_TRUE(MapBearingModel(T_wr, pw, &h));
    return VectorXd(h);
  };
  const Eigen::MatrixXd n_p =
      testkit::NumericalJacobian([&](const VectorXd& x) { return bearing(T, x); }, p);
  // R_world_render = R^ Exp(dphi): the local perturbation of the render pose.
  const Eigen::MatrixXd n_theta = testkit::NumericalJacobian(
      [&](const VectorXd& x) { return bearing(SE3d(T.q() * ExpQuat(Vec3(x)), T.p()), p); },
      VectorXd::Zero(3));
  const Eigen::MatrixXd n_pos = testkit::NumericalJacobian(
      [&](const VectorXd& x) { return bearing(SE3d(T.q(), T.p() + Vec3(x)), p); },
      VectorXd::Zero(3));
  EXPECT_MATRIX_NEAR(d_p, n_p, 1e-7);
  EXPECT_MATRIX_NEAR(d_theta, n_theta, 1e-7);
  EXPECT_MATRIX_NEAR(d_pos, n_pos, 1e-7);
  // A point and a camera displacement cancel: d z / d p_world = -d z / d p_render.
  EXPECT_MATRIX_NEAR(d_p, -d_pos, 1e-15);
}

TEST(MapBearingModelTest, PointBehindTheCameraIsRejected) {
  const SE3d T = RenderPose();
  Vec2 z(7, 7);
  EXPECT_FALSE(MapBearingModel(T, PointInFront(T, Vec3(0.1, 0.1, -1.0)), &z));
  EXPECT_FALSE(MapBearingModel(T, PointInFront(T, Vec3(0.1, 0.1, 0.05)), &z, nullptr, nullptr,
                               nullptr, 0.1));
  EXPECT_EQ(z, Vec2(7, 7)) << "outputs untouched";
}

// Eq. 9 is the first-order covariance of the bearing under the alignment
// noise: sigma_z^2 I + sigma_R^2 J_R J_R^T + sigma_p^2 J_p J_p^T with the
// model's own Jacobians on the render pose.
TEST(MapBearingNoiseTest, IsThePixelNoisePlusTheAlignmentThroughTheModelJacobians) {
  const SE3d T = RenderPose();
  const Vec3 p_render(0.4, 0.25, 3.0);
  const Vec3 p_world = T * p_render;
  Vec2 z;
  Mat23 d_p, d_theta, d_pos;
  ASSERT_TRUE(MapBearingModel(T, p_world, &z, &d_p, &d_theta, &d_pos));
  const Mat3 R_rw = T.R().transpose();
  const double sz = 1.5 / 400.0, sr = 0.01, sp = 0.02;
  EXPECT_MATRIX_NEAR(MapBearingNoise(p_render, R_rw, sz, 0.0, 0.0),
                     Mat2(Mat2::Identity() * sz * sz), 1e-18);
  const Mat2 expected = Mat2::Identity() * sz * sz + sr * sr * d_theta * d_theta.transpose() +
                        sp * sp * d_pos * d_pos.transpose();
  const Mat2 cov = MapBearingNoise(p_render, R_rw, sz, sr, sp);
  EXPECT_MATRIX_NEAR(cov, expected, 1e-15);
  EXPECT_NEAR((cov - cov.transpose()).norm(), 0.0, 1e-18);
  // The alignment term shrinks with depth for the position, not the rotation.
  const Mat2 far = MapBearingNoise(4.0 * p_render, R_rw, 0.0, 0.0, sp);
  const Mat2 near = MapBearingNoise(p_render, R_rw, 0.0, 0.0, sp);
  EXPECT_NEAR(far.trace(), near.trace() / 16.0, 1e-15);
  EXPECT_NEAR(MapBearingNoise(4.0 * p_render, R_rw, 0.0, sr, 0.0).trace(),
              MapBearingNoise(p_render, R_rw, 0.0, sr, 0.0).trace(), 1e-15);
}

TEST(AssociateTrackTest, NearestWithinTheRadiusTiesToTheLaterFeature) {
  const std::vector<ActiveFeature> f = {
      {1, Vec2(10, 10)}, {2, Vec2(12, 10)}, {3, Vec2(11, 11)}, {4, Vec2(9, 11)}};
  EXPECT_EQ(AssociateTrack(Vec2(10.2, 10.1), f, 4.0), 1u);
  EXPECT_EQ(AssociateTrack(Vec2(11.9, 10.0), f, 4.0), 2u);
  // (10, 11) is 1 px from 3 and from 4 (and from 1): the later one wins.
  EXPECT_EQ(AssociateTrack(Vec2(10, 11), f, 4.0), 4u);
  // At exactly the radius it still joins; beyond, none.
  EXPECT_EQ(AssociateTrack(Vec2(14, 10), f, 4.0), 2u);
  EXPECT_EQ(AssociateTrack(Vec2(14.01, 10), f, 4.0), 0u);
  EXPECT_EQ(AssociateTrack(Vec2(10, 10), {}, 4.0), 0u);
}

TEST(AssociateTrackTest, TheSortedAssociatorGivesTheSameTracks) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 424), v(0, 240);
  std::vector<ActiveFeature> f;
  for (FeatureId id = 1; id <= 300; ++id) f.push_back({id, Vec2(u(rng), v(rng))});
  // Exact duplicates and ties on a pixel grid, too.
  for (FeatureId id = 301; id <= 340; ++id) {
    f.push_back({id, Vec2(std::round(u(rng) / 8) * 8, std::round(v(rng) / 8) * 8)});
  }
  f.push_back({341, f[5].uv});
  for (double r : {0.5, 2.0, 6.0}) {
    const TrackAssociator a(f, r * r);
    int joined = 0;
    for (int i = 0; i < 3000; ++i) {
      Vec2 q(u(rng), v(rng));
      if (i % 3 == 0) q = Vec2(std::round(q.x() / 4) * 4, std::round(q.y() / 4) * 4);
      if (i % 7 == 0) q = f[i % f.size()].uv + Vec2(r, 0.0);
      const FeatureId expected = AssociateTrack(q, f, r * r);
      ASSERT_EQ(a.Nearest(q), expected) << "r " << r << " query " << q.transpose();
      joined += expected != 0;
    }
    EXPECT_GT(joined, 100) << "r " << r;
  }
  EXPECT_EQ(TrackAssociator({}, 4.0).Nearest(Vec2(1, 1)), 0u);
}

class MapModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto live = Camera::Create(424, 240, 215.0, 214.0, 211.5, 119.5, DistortionModel::kRadtan,
                               Vec4(-0.05, 0.01, 0.001, -0.0005));
    ASSERT_TRUE(live.ok()) << live.status().ToString();
    live_ = *live;
    auto rendered =
        Camera::Create(424, 240, 216.0, 216.0, 212.0, 120.0, DistortionModel::kNone, Vec4::Zero());
    ASSERT_TRUE(rendered.ok());
    obs_.rendered_camera = *rendered;
    T_world_live_ = RenderPose();
    obs_.T_world_rendered = T_world_live_ * SE3d::Translation(Vec3(0.1, 0, 0));
    obs_.clone_t_ns = 42;
    // Points of the scene and their pixels in both cameras.
    for (const Vec3& p_live : {Vec3(0.3, 0.1, 2.0), Vec3(-0.4, 0.2, 3.0), Vec3(0.1, -0.3, 1.5)}) {
      const Vec3 p_world = T_world_live_ * p_live;
      points_.push_back(p_world);
      MapMatch m;
      ASSERT_TRUE(live_.Project(p_live, &m.uv_live));
      const Vec3 p_r = obs_.T_world_rendered.inverse() * p_world;
      ASSERT_TRUE(obs_.rendered_camera.Project(p_r, &m.uv_rendered));
      // What the worker returns: the pixels undistorted by each camera.
      ASSERT_TRUE(live_.UndistortToNormalized(m.uv_live, &m.xy_live));
      ASSERT_TRUE(obs_.rendered_camera.UndistortToNormalized(m.uv_rendered, &m.z_rendered));
      m.depth_m = p_r.z();
      obs_.matches.push_back(m);
    }
  }
  Camera live_;
  SE3d T_world_live_;
  MapObservations obs_;
  std::vector<Vec3> points_;
};

TEST_F(MapModelTest, BearingsOfTheRenderedViewJoinTheNearestTrack) {
  MapUpdateOptions o;
  o.sigma_px = 2.0;
  const MapUpdater updater(o, live_);
  // A KLT feature at the first match's pixel, one 3 px from the second (too far).
  const std::vector<ActiveFeature> tracks = {{7, obs_.matches[0].uv_live},
                                             {8, obs_.matches[1].uv_live + Vec2(0, 3.0)}};
  const MapMeasurements m = updater.Model(obs_, tracks);
  ASSERT_EQ(m.bearings.size(), 3u);
  EXPECT_TRUE(m.points.empty()) << "mode bearing";
  EXPECT_EQ(m.moved_onto_track, 0) << "the feature is exactly at the keypoint";
  for (size_t i = 0; i < 3; ++i) {
    const MapBearing& b = m.bearings[i];
    Vec2 z;
    ASSERT_TRUE(MapBearingModel(obs_.T_world_rendered, points_[i], &z));
    EXPECT_MATRIX_NEAR(b.view.z, z, 1e-9);
    const Vec3 p_live = T_world_live_.inverse() * points_[i];
    EXPECT_MATRIX_NEAR(b.live_xy, Vec2(p_live.x() / p_live.z(), p_live.y() / p_live.z()), 1e-9);
    EXPECT_TRUE(b.has_live_xy);
    EXPECT_TRUE(b.view.T_world_cam.isApprox(obs_.T_world_rendered));
    // No alignment sigma: the pixel noise of the rendered camera alone.
    EXPECT_MATRIX_NEAR(b.view.cov, Mat2(Mat2::Identity() * std::pow(2.0 / 216.0, 2)), 1e-18);
    // The live keypoint's own noise (finest scale): sigma_px, not the KLT's.
    EXPECT_MATRIX_NEAR(b.live_sigma_xy, Vec2(2.0 / 215.0, 2.0 / 214.0), 1e-15);
  }
  EXPECT_EQ(m.bearings[0].feature_id, 7u);
  EXPECT_EQ(m.bearings[1].feature_id, 0u);
  EXPECT_EQ(m.bearings[2].feature_id, 0u);
  EXPECT_TRUE(MapUpdater::Validate(m).ok());
}

TEST_F(MapModelTest, AMatchNearAKltFeatureIsMovedOntoIt) {
  MapUpdateOptions o;
  o.sigma_px = 2.0;
  const MapUpdater updater(o, live_);
  // The KLT feature of the same surface 1.5 px from the ORB keypoint (the
  // detectors disagree): the rendered view must observe the KLT point.
  const Vec2 uv_klt = obs_.matches[0].uv_live + Vec2(1.2, -0.9);
  const MapMeasurements m = updater.Model(obs_, {{7, uv_klt}});
  ASSERT_EQ(m.bearings.size(), 3u);
  EXPECT_EQ(m.moved_onto_track, 1);
  const MapBearing& b = m.bearings[0];
  EXPECT_EQ(b.feature_id, 7u);
  Vec2 xy_klt;
  ASSERT_TRUE(live_.UndistortToNormalized(uv_klt, &xy_klt));
  EXPECT_MATRIX_NEAR(b.live_xy, xy_klt, 1e-12);
  const Vec2 d = xy_klt - obs_.matches[0].xy_live;
  EXPECT_MATRIX_NEAR(b.view.z, Vec2(obs_.matches[0].z_rendered + d), 1e-12);
  EXPECT_MATRIX_NEAR(
      b.view.cov, Mat2(Mat2::Identity() * (std::pow(2.0 / 216.0, 2) + std::pow(0.1 * d.norm(), 2))),
      1e-18);
  // Physically: the KLT feature's own scene point (the surface at the same
  // depth along its ray) seen from the rendered camera. The shifted view is
  // within the transfer error it is charged with, and far better than the
  // unshifted one.
  const Vec3 p_live_klt =
      (T_world_live_.inverse() * points_[0]).z() * Vec3(xy_klt.x(), xy_klt.y(), 1);
  Vec2 z_true;
  ASSERT_TRUE(MapBearingModel(obs_.T_world_rendered, T_world_live_ * p_live_klt, &z_true));
  EXPECT_LT((b.view.z - z_true).norm(), 0.1 * d.norm());
  EXPECT_LT((b.view.z - z_true).norm(), 0.1 * (obs_.matches[0].z_rendered - z_true).norm());
  // With a zero transfer sigma only the shift remains.
  o.track_offset_rel_sigma = 0.0;
  const MapMeasurements m0 = MapUpdater(o, live_).Model(obs_, {{7, uv_klt}});
  EXPECT_MATRIX_NEAR(m0.bearings[0].view.cov, Mat2(Mat2::Identity() * std::pow(2.0 / 216.0, 2)),
                     1e-18);
}

TEST_F(MapModelTest, AKeypointOfACoarserScaleIsNoisier) {
  MapUpdateOptions o;
  o.sigma_px = 1.5;
  const MapUpdater updater(o, live_);
  obs_.matches[0].live_scale = 1.2 * 1.2;  // ORB octave 2
  obs_.matches[0].rendered_scale = 2.0;
  obs_.matches[1].live_scale = 0.5;  // below the finest scale: clamped to 1
  obs_.matches[2].rendered_scale = std::numeric_limits<double>::quiet_NaN();  // taken as 1
  const MapMeasurements m = updater.Model(obs_, {});
  ASSERT_EQ(m.bearings.size(), 3u);
  EXPECT_MATRIX_NEAR(m.bearings[0].live_sigma_xy, Vec2(1.44 * 1.5 / 215.0, 1.44 * 1.5 / 214.0),
                     1e-15);
  EXPECT_MATRIX_NEAR(m.bearings[0].view.cov, Mat2(Mat2::Identity() * std::pow(3.0 / 216.0, 2)),
                     1e-18);
  EXPECT_MATRIX_NEAR(m.bearings[1].live_sigma_xy, Vec2(1.5 / 215.0, 1.5 / 214.0), 1e-15);
  EXPECT_MATRIX_NEAR(m.bearings[2].view.cov, Mat2(Mat2::Identity() * std::pow(1.5 / 216.0, 2)),
                     1e-18);
  // bearing_depth: the live keypoint's noise is the 2D-3D pixel noise.
  o.mode = MapUpdateMode::kBearingDepth;
  const MapMeasurements md = MapUpdater(o, live_).Model(obs_, {});
  ASSERT_EQ(md.points.size(), 3u);
  EXPECT_MATRIX_NEAR(md.points[0].cov_xy, Mat2(Mat2::Identity() * std::pow(1.44 * 1.5 / 214.5, 2)),
                     1e-18);
}

TEST_F(MapModelTest, AlignmentNoiseIsEvaluatedAtTheRenderedDepthOrTheNominalOne) {
  MapUpdateOptions o;
  o.sigma_align_pos_m = 0.05;
  o.nominal_depth_m = 10.0;
  const MapUpdater updater(o, live_);
  obs_.matches[1].depth_m = 0.0;                                      // none
  obs_.matches[2].depth_m = std::numeric_limits<double>::infinity();  // not a depth either
  const MapMeasurements m = updater.Model(obs_, {});
  ASSERT_EQ(m.bearings.size(), 3u);
  const double sz = o.sigma_px / 216.0;
  const Mat3 R_rw = obs_.T_world_rendered.R().transpose();
  for (size_t i = 0; i < 3; ++i) {
    const Vec2 z = m.bearings[i].view.z;
    const double d = i == 0 ? obs_.matches[0].depth_m : 10.0;
    EXPECT_MATRIX_NEAR(m.bearings[i].view.cov,
                       MapBearingNoise(d * Vec3(z.x(), z.y(), 1.0), R_rw, sz, 0.0, 0.05), 1e-18)
        << i;
  }
  EXPECT_GT(m.bearings[0].view.cov.trace(), m.bearings[1].view.cov.trace())
      << "the true depth (2 m) is nearer than the nominal 10 m";
}

TEST_F(MapModelTest, BearingDepthModeTurnsMatchesWithDepthIntoMapPoints) {
  MapUpdateOptions o;
  o.mode = MapUpdateMode::kBearingDepth;
  o.sigma_align_pos_m = 0.01;
  const MapUpdater updater(o, live_);
  obs_.matches[2].depth_m = 0.0;  // no depth there: it stays a bearing
  const MapMeasurements m = updater.Model(obs_, {});
  ASSERT_EQ(m.points.size(), 2u);
  ASSERT_EQ(m.bearings.size(), 1u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_MATRIX_NEAR(m.points[i].p_world, points_[i], 1e-9);
    const Vec3 p_live = T_world_live_.inverse() * points_[i];
    EXPECT_MATRIX_NEAR(m.points[i].live_xy, Vec2(p_live.x() / p_live.z(), p_live.y() / p_live.z()),
                       1e-9);
    EXPECT_MATRIX_NEAR(m.points[i].cov_xy, Mat2(Mat2::Identity() * std::pow(o.sigma_px / 214.5, 2)),
                       1e-18);
    // Along the ray: the relative depth noise; across: alignment + pixel noise.
    const Vec3 ray = (points_[i] - obs_.T_world_rendered.p()).normalized();
    const double d = obs_.matches[i].depth_m;
    const double across = 0.01 * 0.01 + 1e-8 + std::pow(o.sigma_px / 216.0 * d, 2);
    EXPECT_NEAR(ray.dot(m.points[i].cov_p_world * ray), std::pow(0.01 * d, 2) + across, 1e-12);
  }
  EXPECT_TRUE(MapUpdater::Validate(m).ok());
}

TEST_F(MapModelTest, MatchesWithNonFiniteCoordinatesAreLeftOut) {
  const MapUpdater updater(MapUpdateOptions(), live_);
  obs_.matches[0].xy_live = Vec2(std::numeric_limits<double>::quiet_NaN(), 3.0);
  obs_.matches[1].z_rendered.y() = std::numeric_limits<double>::infinity();
  const MapMeasurements m = updater.Model(obs_, {});
  ASSERT_EQ(m.bearings.size(), 1u);
  Vec2 z;
  ASSERT_TRUE(MapBearingModel(obs_.T_world_rendered, points_[2], &z));
  EXPECT_MATRIX_NEAR(m.bearings[0].view.z, z, 1e-9);
  EXPECT_TRUE(MapUpdater::Validate(m).ok());
}

TEST(MapUpdateOptionsTest, ValidationNamesTheKey) {
  MapUpdateOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.track_association_px = 0.0;
  const Status s = o.Validate("map");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("map.track_association_px"), std::string::npos) << s.message();
  o = MapUpdateOptions();
  o.sigma_align_rot_deg = -1;
  EXPECT_NE(o.Validate("m").message().find("m.sigma_align_rot_deg"), std::string::npos);
  o = MapUpdateOptions();
  o.track_offset_rel_sigma = 1.5;
  EXPECT_NE(o.Validate("map").message().find("map.track_offset_rel_sigma"), std::string::npos);
  EXPECT_EQ(ParseMapUpdateMode("bearing_depth").value(), MapUpdateMode::kBearingDepth);
  EXPECT_FALSE(ParseMapUpdateMode("depth").ok());
  EXPECT_STREQ(MapUpdateModeName(MapUpdateMode::kBearing), "bearing");
}

}  // namespace
}  // namespace nerfvins::estimator
