// Training on a tiny analytic scene (synthetic_scene.h): the field learns the
// held-out views, depth is metric along the camera axis, and training is
// deterministic for a seed whatever the thread count.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <opencv2/core.hpp>

#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/synthetic_scene.h"
#include "plugins/renderer_nerf/trainer.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

// The CI scene: 40 keyframes at 64x48 around the table (5 held out).
SyntheticSceneOptions CiScene() {
  SyntheticSceneOptions o;
  o.width = 64;
  o.height = 48;
  o.frames = 40;
  return o;
}

// Settings sized to train in well under a minute on 2 cores.
NerfOptions CiOptions() {
  NerfOptions o = *PresetOptions("demo");
  o.threads = 2;
  o.model.grid.log2_table_size = 14;
  o.model.grid.max_resolution = 256;
  o.train.iterations = 400;
  o.train.max_seconds = 0;
  o.train.progress = false;
  return o;
}

struct Scene {
  std::string dir;
  KeyframeSet keyframes;
};

Scene MakeScene(const SyntheticSceneOptions& so) {
  Scene s;
  s.dir = testkit::MakeTempDir("scene");
  EXPECT_TRUE(WriteSyntheticMap(s.dir, so).ok());
  auto kf = LoadKeyframes(s.dir);
  EXPECT_TRUE(kf.ok()) << kf.status().ToString();
  s.keyframes = std::move(*kf);
  return s;
}

TEST(TrainSynthetic, TinySceneLearnsHeldOutViews) {
  const Scene scene = MakeScene(CiScene());
  const NerfOptions options = CiOptions();
  auto trainer = Trainer::Create(options, &scene.keyframes);
  ASSERT_TRUE(trainer.ok()) << trainer.status().ToString();
  Trainer& t = **trainer;
  ASSERT_EQ(t.heldout_frames().size(), 5u);

  auto before =
      EvaluateField(t.field(), scene.keyframes, t.heldout_frames(), options.render, t.pool());
  ASSERT_TRUE(before.ok());
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(t.Run(nullptr).ok());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto after =
      EvaluateField(t.field(), scene.keyframes, t.heldout_frames(), options.render, t.pool());
  ASSERT_TRUE(after.ok());
  std::printf(
      "held-out PSNR untrained %.2f dB -> trained %.2f dB (SSIM %.3f -> %.3f), %d iterations in "
      "%.1f s\n",
      before->psnr, after->psnr, before->ssim, after->ssim, t.stats().iteration, seconds);
  EXPECT_LE(before->psnr, 12.0);
  EXPECT_GE(after->psnr, 20.0);
  EXPECT_GT(after->ssim, before->ssim);
  // Empty space got pruned: far fewer occupied cells than the visible ones.
  EXPECT_LT(t.field().occupancy.occupied_fraction(), 0.5);

  // Depth: z along the camera axis in metres, against the ray-cast ground
  // truth, on pixels with a confident opacity.
  FieldRenderer renderer(t.pool());
  const Keyframe& f = scene.keyframes.frames[t.heldout_frames()[1]];
  RenderedImage img;
  ASSERT_TRUE(renderer.Render(t.field(), f.T_map_cam, f.camera, options.render, &img).ok());
  cv::Mat rgb, depth_gt;
  RenderSynthetic(f.T_map_cam, f.camera, &rgb, &depth_gt);
  std::vector<double> err;
  for (int i = 0; i < img.width * img.height; ++i)
    if (img.depth[i] > 0)
      err.push_back(std::abs(img.depth[i] - depth_gt.at<float>(i / img.width, i % img.width)));
  ASSERT_GT(err.size(), size_t(img.width * img.height / 2));
  std::nth_element(err.begin(), err.begin() + err.size() / 2, err.end());
  std::printf("median |depth error| %.3f m on %zu pixels\n", err[err.size() / 2], err.size());
  EXPECT_LT(err[err.size() / 2], 0.15);
}

TEST(TrainSynthetic, DeterministicForSeedAndThreads) {
  SyntheticSceneOptions so = CiScene();
  so.frames = 10;
  const Scene scene = MakeScene(so);
  NerfOptions o = CiOptions();
  o.train.iterations = 40;
  o.occupancy.warmup_iterations = 16;
  o.occupancy.update_interval = 8;
  std::vector<std::vector<float>> params;
  for (int threads : {1, 2, 2}) {
    o.threads = threads;
    auto t = Trainer::Create(o, &scene.keyframes);
    ASSERT_TRUE(t.ok());
    ASSERT_TRUE((*t)->Run(nullptr).ok());
    std::vector<float> p = (*t)->field().model.grid().params();
    const auto& m = (*t)->field().model.mlp_params();
    p.insert(p.end(), m.begin(), m.end());
    params.push_back(p);
  }
  EXPECT_EQ(params[0], params[1]) << "1 vs 2 threads";
  EXPECT_EQ(params[1], params[2]) << "two runs with 2 threads";
  o.train.seed = 2;
  auto t = Trainer::Create(o, &scene.keyframes);
  ASSERT_TRUE((*t)->Run(nullptr).ok());
  EXPECT_NE((*t)->field().model.mlp_params(),
            std::vector<float>(params[0].end() - (*t)->field().model.mlp_params().size(),
                               params[0].end()));
}

TEST(TrainSynthetic, HoldOutSplit) {
  SyntheticSceneOptions so = CiScene();
  so.frames = 17;
  const Scene scene = MakeScene(so);
  NerfOptions o = CiOptions();
  o.train.holdout_every = 8;
  auto t = Trainer::Create(o, &scene.keyframes);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ((*t)->heldout_frames(), (std::vector<int>{0, 8, 16}));
  EXPECT_EQ((*t)->train_frames().size(), 14u);
  o.train.holdout_every = 0;
  t = Trainer::Create(o, &scene.keyframes);
  EXPECT_TRUE((*t)->heldout_frames().empty());
}

TEST(SceneSpace, BoundsFromPosesWithMargin) {
  SyntheticSceneOptions so = CiScene();
  so.frames = 6;
  so.write_bounds = false;
  const Scene scene = MakeScene(so);
  ASSERT_FALSE(scene.keyframes.has_scene_bounds);
  SceneOptions o;
  o.margin = 0.5;
  std::vector<int> all = {0, 1, 2, 3, 4, 5};
  auto s = MakeSceneSpace(o, scene.keyframes, all);
  ASSERT_TRUE(s.ok());
  for (const auto& f : scene.keyframes.frames) {
    EXPECT_TRUE((f.T_map_cam.p().array() >= s->bounds_min().array() + 0.5 - 1e-9).all());
    EXPECT_TRUE((f.T_map_cam.p().array() <= s->bounds_max().array() - 0.5 + 1e-9).all());
  }
  o.bounds_min = {-1, -1, -1};
  o.bounds_max = {1, 2, 3};
  s = MakeSceneSpace(o, scene.keyframes, all);
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->bounds_max().isApprox(Vec3(1, 2, 3)));
}

}  // namespace
}  // namespace nerfvins::nerf
