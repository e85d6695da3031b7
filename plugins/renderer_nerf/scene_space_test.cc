#include "plugins/renderer_nerf/scene_space.h"

#include <gtest/gtest.h>

#include <random>

#include "plugins/renderer_nerf/occupancy_grid.h"

namespace nerfvins::nerf {
namespace {

double DistanceToRay(const Vec3& p, const Vec3& o, const Vec3& d) {
  const Vec3 q = p - o;
  return (q - q.dot(d) * d).norm();
}

TEST(SceneSpace, AabbRaysMapBackOntoTheMapRay) {
  auto s = SceneSpace::Aabb(Vec3(-2, -1, 0), Vec3(2, 3, 2.5));
  ASSERT_TRUE(s.ok());
  EXPECT_DOUBLE_EQ(s->scale(), 0.25);
  std::mt19937 rng(1);
  std::normal_distribution<double> g(0, 1);
  const Vec3 o(0.3, 0.5, 1.2);
  const Vec3 fwd = Vec3(1, 0.2, -0.1).normalized();
  for (int i = 0; i < 20; ++i) {
    const Vec3 d = Vec3(g(rng), g(rng), g(rng)).normalized();
    ModelRay r;
    ASSERT_TRUE(s->ToModelRay(o, d, fwd, &r));
    EXPECT_NEAR(r.t_near, 0.0, 1e-6);  // the origin is inside the box
    for (float t : {r.t_near, 0.5f * (r.t_near + r.t_far), r.t_far}) {
      const Vec3 pm = (r.o + t * r.d).cast<double>();
      EXPECT_TRUE((pm.array() >= -1e-5).all() && (pm.array() <= 1 + 1e-5).all());
      const Vec3 pw = s->ModelToMap(pm);
      EXPECT_NEAR(DistanceToRay(pw, o, d), 0.0, 1e-5);
      EXPECT_NEAR((pw - o).norm(), t / s->scale(), 1e-4);
      EXPECT_NEAR(r.depth_per_t * t, (pw - o).dot(fwd), 1e-4);
    }
  }
}

TEST(SceneSpace, NdcRaysMapBackOntoTheMapRay) {
  const SE3d T_map_ref(ExpQuat(Vec3(0.2, -0.3, 0.1)), Vec3(1, -2, 0.5));
  const double near = 0.8;
  auto s = SceneSpace::Ndc(T_map_ref, near, 1.6, 2.1);
  ASSERT_TRUE(s.ok());
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  int tested = 0;
  for (int i = 0; i < 50; ++i) {
    // Cameras near the reference looking roughly along its z axis.
    const Vec3 o = T_map_ref * Vec3(0.2 * u(rng), 0.2 * u(rng), 0.1 * u(rng));
    const Vec3 d = (T_map_ref.q() * Vec3(0.3 * u(rng), 0.3 * u(rng), 1.0)).normalized();
    const Vec3 fwd = T_map_ref.q() * Vec3(0, 0, 1);
    ModelRay r;
    if (!s->ToModelRay(o, d, fwd, &r)) continue;
    ++tested;
    double prev = -1;
    for (int k = 0; k <= 10; ++k) {
      const float t = r.t_near + (r.t_far - r.t_near) * 0.98f * k / 10.0f;
      const Vec3 pm = (r.o + t * r.d).cast<double>();
      const Vec3 pw = s->ModelToMap(pm);
      const double along = (pw - o).dot(d);
      EXPECT_NEAR(DistanceToRay(pw, o, d), 0.0, 1e-3 * std::max(1.0, along)) << "k " << k;
      EXPECT_GT(along, prev);  // moves away from the camera
      prev = along;
      // In front of the near plane of the reference camera.
      EXPECT_GE((T_map_ref.inverse() * pw).z(), near - 1e-4);
      Vec3 back;
      ASSERT_TRUE(s->MapToModel(pw, &back));
      EXPECT_TRUE(back.isApprox(pm, 1e-4));
      EXPECT_NEAR(s->SampleDepth(pm.cast<float>(), o, fwd), (pw - o).dot(fwd),
                  1e-3 * std::max(1.0, along));
    }
  }
  EXPECT_GT(tested, 30);
  // A ray pointing backwards never reaches the field.
  ModelRay r;
  EXPECT_FALSE(s->ToModelRay(T_map_ref.p(), T_map_ref.q() * Vec3(0, 0, -1), Vec3::UnitZ(), &r));
}

TEST(OccupancyGrid, MarchSkipsEmptyCellsAndStopsAtTheEnd) {
  OccupancyGrid g(16);
  for (int i = 0; i < g.num_cells(); ++i) g.density()[i] = 0;
  // One occupied cell at (8, 8, 8).
  g.density()[g.CellIndex(8, 8, 8)] = 10;
  g.Rebuild(1);
  EXPECT_EQ(g.num_occupied(), 1);
  MarchParams mp;
  mp.dt_min = 0.01f;
  mp.dt_max = 0.16f;
  const Eigen::Vector3f o(0.0f, 8.5f / 16, 8.5f / 16), d(1, 0, 0);
  float t = 0, ts[64], dts[64];
  const int n = MarchRay(g, o, d, &t, 1.0f, mp, 64, ts, dts);
  // Samples only inside [8/16, 9/16) along x, every dt_min.
  ASSERT_GE(n, 6);
  ASSERT_LE(n, 7);
  for (int i = 0; i < n; ++i) {
    EXPECT_GE(ts[i], 0.5f - 1e-4f);
    EXPECT_LT(ts[i], 9.0f / 16);
    EXPECT_FLOAT_EQ(dts[i], 0.01f);
  }
  EXPECT_GE(t, 1.0f);
  // A ray missing the cell gets no samples.
  const Eigen::Vector3f o2(0.0f, 2.5f / 16, 8.5f / 16);
  t = 0;
  EXPECT_EQ(MarchRay(g, o2, d, &t, 1.0f, mp, 64, ts, dts), 0);
}

}  // namespace
}  // namespace nerfvins::nerf
