// The radiance field against renderer_mesh at the same pose: keyframes of a
// textured mesh room (renderer_mesh's ArTableLikeScene, rendered by the mesh
// plugin through the plugin host) train a small field; on held-out poses the
// field's image and depth must match the mesh plugin's, in the exact and the
// baked render modes, and the baked render must match the exact one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plugins/renderer_mesh/test_scene.h"
#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/image_metrics.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/trainer.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 48;
constexpr int kW = 64, kH = 48;

Camera TestCamera() {
  const double f = 0.5 * kW / std::tan(0.5 * 75.0 * M_PI / 180.0);
  return *Camera::Create(kW, kH, f, f, 0.5 * kW - 0.5, 0.5 * kH - 0.5, DistortionModel::kNone,
                         Vec4::Zero());
}

// Cameras on a circle around the table (table top at z = 0.75 m), looking at
// it from slightly varying heights; OpenCV axes (z forward, y down).
SE3d OrbitPose(int i) {
  const double a = 2.0 * M_PI * i / kFrames;
  const Vec3 p(1.7 * std::cos(a), 1.7 * std::sin(a), 1.35 + 0.15 * std::sin(3.0 * a));
  const Vec3 target(0.25 * std::cos(a + 1.0), 0.25 * std::sin(a + 1.0), 0.7);
  const Vec3 z = (target - p).normalized();
  const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();
  const Vec3 y = z.cross(x);
  Mat3 R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return SE3d(Quat(R), p);
}

cv::Mat ToFloat(const RenderedImage& img) {
  cv::Mat m(img.height, img.width, CV_32FC3, const_cast<float*>(img.rgb.data()));
  return m.clone();
}

TEST(NerfVsMesh, MatchesTheMeshRendererAtTheSamePose) {
  const std::string dir = testkit::MakeTempDir("nerf_vs_mesh");
  namespace ts = mesh::test_scene;
  ASSERT_TRUE(ts::WriteScene(dir + "/scene", ts::ArTableLikeScene()).ok());
  PluginHostOptions ho;
  ho.search_dirs = {testkit::PluginDir()};
  ho.use_env_path = false;
  PluginHost host(ho);
  auto mesh = host.CreateRenderer("mesh", "scene_dir: " + dir + "/scene\nthreads: 2\n");
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();

  // Keyframes rendered by the mesh plugin.
  const Camera cam = TestCamera();
  fs::create_directories(dir + "/images");
  std::vector<Keyframe> frames;
  std::vector<cv::Mat> mesh_depth;
  for (int i = 0; i < kFrames; ++i) {
    Keyframe kf;
    kf.index = i;
    kf.camera = cam;
    kf.T_map_cam = OrbitPose(i);
    char name[64];
    std::snprintf(name, sizeof(name), "images/%06d.png", i);
    kf.file_path = name;
    auto view = (*mesh)->Render(kf.T_map_cam, cam);
    ASSERT_TRUE(view.ok()) << view.status().ToString();
    cv::Mat bgr;
    cv::cvtColor(view->rgb, bgr, cv::COLOR_RGB2BGR);
    ASSERT_TRUE(cv::imwrite(dir + "/" + name, bgr));
    mesh_depth.push_back(view->depth.clone());
    frames.push_back(kf);
  }
  const Vec3 bmin(-3.05, -3.05, -0.05), bmax(3.05, 3.05, 2.85);  // the room
  ASSERT_TRUE(WriteTransformsJson(dir + "/transforms.json", frames, &bmin, &bmax).ok());
  auto keyframes = LoadKeyframes(dir);
  ASSERT_TRUE(keyframes.ok()) << keyframes.status().ToString();

  // A small field, sized to train in well under a minute on 2 cores.
  NerfOptions o = *PresetOptions("demo");
  o.threads = 2;
  o.model.grid.log2_table_size = 15;
  o.model.grid.max_resolution = 512;
  o.train.iterations = 600;
  o.train.max_seconds = 0;
  o.train.progress = false;
  o.train.holdout_every = 8;
  o.occupancy.resolution = 64;  // a small scene: 64^3 cells, bricks of 2^3 voxels
  o.render.bake_subdivision = 2;
  auto trainer = Trainer::Create(o, &*keyframes);
  ASSERT_TRUE(trainer.ok()) << trainer.status().ToString();
  Trainer& t = **trainer;
  ASSERT_TRUE(t.Run(nullptr).ok());

  auto baked = BakedField::Bake(t.field(), o.render.bake_subdivision, o.render.bake_min_alpha,
                                o.render.step_scale, t.pool(), o.render.bake_max_mb);
  ASSERT_TRUE(baked.ok()) << baked.status().ToString();
  FieldRenderer renderer(t.pool());
  double psnr_exact = 0, psnr_baked = 0, psnr_baked_exact = 0, ssim_exact = 0;
  std::vector<double> depth_err;
  int n = 0;
  for (int i : t.heldout_frames()) {
    const Keyframe& f = keyframes->frames[i];
    RenderedImage exact, fast;
    RenderOptions ro = o.render;
    ro.mode = "exact";
    ASSERT_TRUE(renderer.Render(t.field(), f.T_map_cam, cam, ro, &exact).ok());
    ASSERT_TRUE(renderer.RenderBaked(*baked, f.T_map_cam, cam, o.render, &fast).ok());
    cv::Mat gt;
    f.rgb.convertTo(gt, CV_32FC3, 1.0 / 255.0);  // the mesh plugin's image at this pose
    const cv::Mat e = ToFloat(exact), b = ToFloat(fast);
    psnr_exact += Psnr(e, gt);
    ssim_exact += Ssim(e, gt);
    psnr_baked += Psnr(b, gt);
    psnr_baked_exact += Psnr(b, e);
    for (int p = 0; p < kW * kH; ++p) {
      const float dm = mesh_depth[i].at<float>(p / kW, p % kW);
      if (exact.depth[p] > 0 && dm > 0 && std::isfinite(dm))
        depth_err.push_back(std::abs(exact.depth[p] - dm));
    }
    ++n;
  }
  ASSERT_EQ(n, 6);
  psnr_exact /= n;
  ssim_exact /= n;
  psnr_baked /= n;
  psnr_baked_exact /= n;
  ASSERT_GT(depth_err.size(), size_t(n * kW * kH / 2));
  std::nth_element(depth_err.begin(), depth_err.begin() + depth_err.size() / 2, depth_err.end());
  const double median_depth_err = depth_err[depth_err.size() / 2];
  std::printf(
      "vs renderer_mesh on %d held-out poses: exact PSNR %.2f dB (SSIM %.3f), baked %.2f dB; "
      "baked vs exact %.2f dB; median |depth - mesh depth| %.3f m; bake %d bricks x %d^3\n",
      n, psnr_exact, ssim_exact, psnr_baked, psnr_baked_exact, median_depth_err,
      baked->stats().bricks, baked->stats().subdivision);
  EXPECT_GE(psnr_exact, 21.0);
  EXPECT_GE(psnr_baked, psnr_exact - 1.5);
  EXPECT_GE(psnr_baked_exact, 24.0);
  EXPECT_LT(median_depth_err, 0.15);
}

}  // namespace
}  // namespace nerfvins::nerf
