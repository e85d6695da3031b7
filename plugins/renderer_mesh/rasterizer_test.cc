// Unit tests of the rendering core (no plugin boundary): fast log2, texture
// sampling, shading, near clipping, determinism, anti-aliasing. (The thread
// pool is the SDK's, tested in plugins/sdk/src/thread_pool_test.cc.)
#include "plugins/renderer_mesh/rasterizer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "plugins/renderer_mesh/test_scene.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::mesh {
namespace {

namespace ts = test_scene;

Camera PinholeCamera(int w = 160, int h = 120, double f = 100.0) {
  return *Camera::Create(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0, DistortionModel::kNone,
                         Vec4::Zero());
}

std::shared_ptr<const Scene> Load(const ts::Spec& spec, const std::string& tag) {
  const std::string dir = testkit::MakeTempDir(tag);
  EXPECT_TRUE(ts::WriteScene(dir, spec).ok());
  Result<std::shared_ptr<const Scene>> s = LoadScene(dir);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? *s : nullptr;
}

/// Camera at `p` looking at `target`, world z up (OpenCV axes: y down).
SE3d LookAt(const Vec3& p, const Vec3& target) {
  const Vec3 z = (target - p).normalized();
  const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();
  const Vec3 y = z.cross(x);
  Mat3 R;
  R.col(0) = x, R.col(1) = y, R.col(2) = z;
  return SE3d(R, p);
}

TEST(FastLog2, MatchesStdLog2) {
  double max_err = 0;
  for (double x = 1e-20; x < 1e20; x *= 1.0137) {
    max_err = std::max(max_err, std::abs(FastLog2(static_cast<float>(x)) - std::log2(x)));
  }
  EXPECT_LT(max_err, 1e-4);
  EXPECT_EQ(FastLog2(0.0f), -100.0f);
}

TEST(Texture, MipmapsAndOpenGlStyleCoordinates) {
  // 4x2 texture: distinct grey per texel, top row first.
  std::vector<uint8_t> rgb;
  for (int i = 0; i < 8; ++i)
    for (int c = 0; c < 3; ++c) rgb.push_back(static_cast<uint8_t>(10 * i + c));
  auto t = Texture::FromRgb(rgb.data(), 4, 2);
  ASSERT_EQ(t->levels(), 3);  // 4x2, 2x1, 1x1
  EXPECT_EQ(t->width(1), 2);
  EXPECT_EQ(t->height(1), 1);
  float out[3];
  // Centre of the top-left texel: u = 0.5/4, v = 1 - 0.5/2 (v up).
  t->Sample(0.125f, 0.75f, 0.0f, TextureWrap::kClamp, TextureFilter::kBilinear, out);
  EXPECT_NEAR(out[0], 0.0f, 1e-3);
  EXPECT_NEAR(out[2], 2.0f, 1e-3);
  // Bottom-right texel (index 7).
  t->Sample(0.875f, 0.25f, 0.0f, TextureWrap::kClamp, TextureFilter::kBilinear, out);
  EXPECT_NEAR(out[0], 70.0f, 1e-3);
  // Halfway between texels 0 and 1 horizontally.
  t->Sample(0.25f, 0.75f, 0.0f, TextureWrap::kClamp, TextureFilter::kBilinear, out);
  EXPECT_NEAR(out[0], 5.0f, 1e-3);
  // Repeat wraps: u = 1.125 is the same as 0.125.
  t->Sample(1.125f, 0.75f, 0.0f, TextureWrap::kRepeat, TextureFilter::kBilinear, out);
  EXPECT_NEAR(out[0], 0.0f, 1e-3);
  // The 1x1 level is the mean of all texels (box filter): (0+...+70)/8 = 35.
  t->Sample(0.3f, 0.6f, 10.0f, TextureWrap::kRepeat, TextureFilter::kTrilinear, out);
  EXPECT_NEAR(out[0], 35.0f, 1.0f);
  // Trilinear halfway between level 0 and level 1 at a texel centre of level 1.
  float l0[3], l1[3], mid[3];
  t->Sample(0.25f, 0.5f, 0.0f, TextureWrap::kClamp, TextureFilter::kTrilinear, l0);
  t->Sample(0.25f, 0.5f, 1.0f, TextureWrap::kClamp, TextureFilter::kTrilinear, l1);
  t->Sample(0.25f, 0.5f, 0.5f, TextureWrap::kClamp, TextureFilter::kTrilinear, mid);
  EXPECT_NEAR(mid[0], 0.5f * (l0[0] + l1[0]), 0.01f);
}

TEST(Rasterizer, FlatColourLambertShadingAndBackground) {
  ts::Spec spec;
  spec.ambient = 0.3;
  spec.diffuse = 0.5;
  spec.direction_to_light = Vec3(0, 0, -1);  // towards -z; |n.l| is two-sided
  spec.background_rgb = {1, 2, 3};
  ts::Mesh q = ts::Quad("q", Vec3(-1, -1, 3), Vec3(2, 0, 0), Vec3(0, 2, 0));
  q.color_rgb = {200, 100, 50};
  spec.meshes.push_back(q);
  auto scene = Load(spec, "flat");
  ASSERT_TRUE(scene);
  ThreadPool pool(2);
  Rasterizer r;
  RenderBuffers out;
  const Camera cam = PinholeCamera();
  ASSERT_TRUE(r.Render(*scene, SE3d(), cam, RenderSettings(), pool, &out).ok());
  // Centre: quad at z = 3 (covers |x/z| <= 1/3, i.e. +-33 px around the centre).
  const size_t c = static_cast<size_t>(60) * 160 + 80;
  EXPECT_EQ(out.rgb[3 * c + 0], 160);  // 200 * 0.8
  EXPECT_EQ(out.rgb[3 * c + 1], 80);
  EXPECT_EQ(out.rgb[3 * c + 2], 40);
  EXPECT_FLOAT_EQ(out.depth[c], 3.0f);
  EXPECT_EQ(out.rgb[0], 1);  // corner: background
  EXPECT_EQ(out.rgb[2], 3);
  EXPECT_EQ(out.depth[0], 0.0f);
  // Coverage: pixels with |u - cx| <= 33.33 px are covered.
  int covered = 0;
  for (int u = 0; u < 160; ++u) covered += out.depth[60 * 160 + u] > 0;
  EXPECT_EQ(covered, 66);  // |u - 79.5| <= 33.33 px: u = 47..112
}

TEST(Rasterizer, NearPlaneClippingKeepsExactDepthOfAFloorBehindTheCamera) {
  // A large floor that extends behind the camera: its triangles cross z = near.
  ts::Spec spec;
  ts::Mesh floor =
      ts::Quad("floor", Vec3(-20, -20, 0), Vec3(40, 0, 0), Vec3(0, 40, 0), 1, 1, 40, 40);
  floor.texture = ts::NoiseTexture(128, 128, 3);
  spec.meshes.push_back(floor);
  auto scene = Load(spec, "floor");
  ASSERT_TRUE(scene);
  ThreadPool pool(2);
  Rasterizer r;
  RenderBuffers out;
  const Camera cam = PinholeCamera(200, 150, 120);
  const SE3d T_world_cam = LookAt(Vec3(0.3, -0.2, 1.2), Vec3(2.0, 1.0, 0.0));
  ASSERT_TRUE(r.Render(*scene, T_world_cam, cam, RenderSettings(), pool, &out).ok());
  EXPECT_GT(r.last_stats().setup_triangles, 0);
  // Analytic depth of the plane z_world = 0 along each pixel ray.
  const SE3d T_cam_world = T_world_cam.inverse();
  const Vec3 n_c = T_cam_world.R() * Vec3(0, 0, 1);
  const double d_c = n_c.dot(T_cam_world.p());  // plane: n_c . X = d_c
  int hits = 0, misses = 0;
  double max_err = 0;
  for (int v = 0; v < 150; ++v)
    for (int u = 0; u < 200; ++u) {
      Vec2 m;
      ASSERT_TRUE(cam.UndistortToNormalized(Vec2(u, v), &m));
      const double denom = n_c.dot(Vec3(m.x(), m.y(), 1.0));
      const double z = d_c / denom;
      const float got = out.depth[v * 200 + u];
      const bool expect_hit = z > 0 && z < 60;  // inside the 40 m floor
      if (expect_hit && z < 15) {
        ++hits;
        max_err = std::max(max_err, std::abs(got - z));
      } else if (!(z > 0)) {
        ++misses;
        EXPECT_EQ(got, 0.0f) << "sky pixel " << u << "," << v;
      }
    }
  EXPECT_GT(hits, 10000);
  EXPECT_GT(misses, 1000);
  EXPECT_LT(max_err, 2e-5 * 15);
}

TEST(Rasterizer, ImageDoesNotDependOnTheThreadCount) {
  const ts::Spec spec = ts::ArTableLikeScene();
  auto scene = Load(spec, "room");
  ASSERT_TRUE(scene);
  const Camera cam = *Camera::Create(424, 240, 208.4, 207.5, 210.3, 118.6, DistortionModel::kRadtan,
                                     Vec4(-0.0457, 0.0342, -0.0004, 0.0004));
  const SE3d T = LookAt(Vec3(1.8, -1.5, 1.5), Vec3(0, 0, 0.75));
  RenderBuffers ref;
  for (int threads : {1, 2, 3, 5}) {
    ThreadPool pool(threads);
    Rasterizer r;
    RenderBuffers out;
    ASSERT_TRUE(r.Render(*scene, T, cam, RenderSettings(), pool, &out).ok());
    if (threads == 1) {
      ref = out;
      // Sanity: most of the image is covered by the room.
      int covered = 0;
      for (float d : out.depth) covered += d > 0;
      EXPECT_GT(covered, 0.99 * 424 * 240);
      continue;
    }
    EXPECT_TRUE(out.rgb == ref.rgb) << threads << " threads";
    EXPECT_TRUE(out.depth == ref.depth) << threads << " threads";
  }
}

TEST(Rasterizer, CachesRaysOfRecentCamerasAndRendersThemIdentically) {
  ts::Spec spec;
  ts::Mesh q = ts::Quad("q", Vec3(-4, -3, 5), Vec3(8, 0, 0), Vec3(0, 6, 0), 2, 2);
  q.texture = ts::NoiseTexture(256, 192, 11);
  spec.meshes.push_back(q);
  auto scene = Load(spec, "cache");
  ASSERT_TRUE(scene);
  ThreadPool pool(2);
  Rasterizer r;
  const Camera full = *Camera::Create(160, 120, 100, 100, 79.5, 59.5, DistortionModel::kRadtan,
                                      Vec4(-0.05, 0.03, 0.001, -0.001));
  const Camera half = full.Scaled(0.5);
  RenderBuffers a, b, c;
  ASSERT_TRUE(r.Render(*scene, SE3d(), full, RenderSettings(), pool, &a).ok());
  EXPECT_FALSE(r.last_stats().camera_cached);
  ASSERT_TRUE(r.Render(*scene, SE3d(), half, RenderSettings(), pool, &b).ok());
  EXPECT_FALSE(r.last_stats().camera_cached);
  EXPECT_EQ(b.width, 80);
  ASSERT_TRUE(r.Render(*scene, SE3d(), full, RenderSettings(), pool, &c).ok());
  EXPECT_TRUE(r.last_stats().camera_cached);
  EXPECT_TRUE(a.rgb == c.rgb);
  EXPECT_TRUE(a.depth == c.depth);
  // A different distortion is a different camera.
  Camera other = full;
  Vec8 p = other.params();
  p[4] = -0.04;
  other.set_params(p);
  ASSERT_TRUE(r.Render(*scene, SE3d(), other, RenderSettings(), pool, &c).ok());
  EXPECT_FALSE(r.last_stats().camera_cached);
}

TEST(Rasterizer, MipmappingRemovesAliasingOfFineTexture) {
  // A one-texel checkerboard far away: nearest sampling aliases (values 0 or
  // 255), trilinear sampling averages to ~127.
  ts::Spec spec;
  ts::Mesh q = ts::Quad("q", Vec3(-4, -3, 10), Vec3(8, 0, 0), Vec3(0, 6, 0));
  q.texture = ts::CheckerTexture(1024, 768, 1);
  spec.meshes.push_back(q);
  auto scene = Load(spec, "checker");
  ASSERT_TRUE(scene);
  ThreadPool pool(2);
  const Camera cam = PinholeCamera(160, 120, 100);
  auto stats = [&](TextureFilter f, double* mean, double* sd) {
    Rasterizer r;
    RenderBuffers out;
    RenderSettings s;
    s.filter = f;
    ASSERT_TRUE(r.Render(*scene, SE3d(), cam, s, pool, &out).ok());
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int v = 30; v < 90; ++v)
      for (int u = 40; u < 120; ++u) {
        const double x = out.rgb[3 * (v * 160 + u)];
        sum += x, sum2 += x * x, ++n;
      }
    *mean = sum / n;
    *sd = std::sqrt(std::max(0.0, sum2 / n - *mean * *mean));
  };
  double m_tri, sd_tri, m_near, sd_near;
  stats(TextureFilter::kTrilinear, &m_tri, &sd_tri);
  stats(TextureFilter::kNearest, &m_near, &sd_near);
  EXPECT_NEAR(m_tri, 127.5, 6.0);
  EXPECT_LT(sd_tri, 10.0);
  EXPECT_GT(sd_near, 80.0);
}

}  // namespace
}  // namespace nerfvins::mesh
