#include "server/estimator/triangulation.h"

#include <gtest/gtest.h>

#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

TriangulationView View(const SE3d& T_world_cam, const Vec3& p_world) {
  TriangulationView v;
  v.T_world_cam = T_world_cam;
  const Vec3 pc = T_world_cam.inverse() * p_world;
  v.z = Vec2(pc.x() / pc.z(), pc.y() / pc.z());
  v.W = Mat2::Identity() * 400.0;
  return v;
}

// Cameras along a short arc looking roughly along +x of the world.
std::vector<SE3d> Cameras(int n, double baseline) {
  std::vector<SE3d> T;
  Mat3 R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // cam z = world x
  for (int i = 0; i < n; ++i) {
    const double s = static_cast<double>(i) / std::max(1, n - 1);
    T.push_back(SE3d(R * ExpSO3(Vec3(0.02 * s, -0.03 * s, 0.01 * s)),
                     Vec3(0, baseline * s, 0.1 * baseline * s)));
  }
  return T;
}

TEST(TriangulationTest, ExactObservationsGiveThePoint) {
  const Vec3 p(4.0, 0.7, -0.3);
  std::vector<TriangulationView> views;
  for (const SE3d& T : Cameras(6, 0.4)) views.push_back(View(T, p));
  const TriangulationResult r = Triangulate(views, TriangulationOptions{});
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT((r.p_world - p).norm(), 1e-6);
  EXPECT_LT(r.rms_sigma, 1e-6);
  EXPECT_GT(r.parallax_deg, 1.0);
}

TEST(TriangulationTest, FixedPoseViewsJoinAsExtraViews) {
  // One clone view plus two rendered views 10 cm aside (the map update).
  const Vec3 p(3.0, -0.4, 0.6);
  const std::vector<SE3d> T = Cameras(1, 0.0);
  std::vector<TriangulationView> views{View(T[0], p)};
  for (double dy : {0.1, -0.1}) {
    views.push_back(View(T[0] * SE3d::Translation(Vec3(dy, 0, 0)), p));
  }
  const TriangulationResult r = Triangulate(views, TriangulationOptions{});
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT((r.p_world - p).norm(), 1e-6);
}

TEST(TriangulationTest, NoisyObservationsRefineBeyondTheLinearSolution) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1.0 / 400.0);
  const Vec3 p(5.0, 0.2, 0.4);
  std::vector<TriangulationView> views;
  for (const SE3d& T : Cameras(10, 0.6)) {
    TriangulationView v = View(T, p);
    v.z += Vec2(n(rng), n(rng));
    views.push_back(v);
  }
  const TriangulationResult r = Triangulate(views, TriangulationOptions{});
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_LT((r.p_world - p).norm(), 0.3);
  EXPECT_GT(r.iterations, 0);
  EXPECT_LT(r.rms_sigma, 2.0);
}

TEST(TriangulationTest, ReportsWhyItFails) {
  const Vec3 p(4.0, 0.0, 0.0);
  TriangulationOptions o;
  // One view.
  EXPECT_EQ(Triangulate({View(Cameras(1, 0)[0], p)}, o).failure,
            TriangulationFailure::kTooFewViews);
  // No baseline: the rays are parallel.
  std::vector<TriangulationView> same;
  for (int i = 0; i < 4; ++i) same.push_back(View(SE3d(Cameras(1, 0)[0].R(), Vec3::Zero()), p));
  const TriangulationResult r0 = Triangulate(same, o);
  EXPECT_FALSE(r0.ok());
  EXPECT_TRUE(r0.failure == TriangulationFailure::kIllConditioned ||
              r0.failure == TriangulationFailure::kLowParallax)
      << TriangulationFailureName(r0.failure);
  EXPECT_FALSE(r0.message.empty());
  // Tiny baseline: low parallax.
  std::vector<TriangulationView> tiny;
  for (const SE3d& T : Cameras(4, 0.01)) tiny.push_back(View(T, p));
  o.max_condition = 1e12;
  EXPECT_EQ(Triangulate(tiny, o).failure, TriangulationFailure::kLowParallax);
  // Too far / too close.
  std::vector<TriangulationView> far;
  for (const SE3d& T : Cameras(4, 2.0)) far.push_back(View(T, Vec3(80, 0, 0)));
  EXPECT_EQ(Triangulate(far, TriangulationOptions{}).failure, TriangulationFailure::kTooFar);
  std::vector<TriangulationView> close;
  for (const SE3d& T : Cameras(4, 0.1)) close.push_back(View(T, Vec3(0.05, 0.05, 0.0)));
  const TriangulationResult rc = Triangulate(close, TriangulationOptions{});
  EXPECT_EQ(rc.failure, TriangulationFailure::kTooClose) << rc.message;
  // Inconsistent observations: large residual.
  std::vector<TriangulationView> bad;
  for (const SE3d& T : Cameras(5, 0.5)) bad.push_back(View(T, p));
  bad[2].z += Vec2(0.05, -0.05);
  EXPECT_EQ(Triangulate(bad, TriangulationOptions{}).failure, TriangulationFailure::kLargeResidual);
}

TEST(TriangulationTest, OptionsValidateNamesTheField) {
  TriangulationOptions o;
  o.min_depth = -1;
  const Status s = o.Validate("msckf.triangulation");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("msckf.triangulation.min_depth"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace nerfvins::estimator
