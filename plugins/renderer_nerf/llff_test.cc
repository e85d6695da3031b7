// Real photographs (bench, label "slow"): the LLFF "fern" capture from
// ../shared/data/llff_fern, converted into a map folder, trained on 17 of the
// 20 images (frames 0, 8, 16 held out, the LLFF convention), evaluated on the
// other 3. The field lives in NDC space (forward-facing capture) with the near
// plane at 3/4 of the smallest LLFF depth bound.
//
//   ctest -R renderer_nerf_llff   (or run build/bin/renderer_nerf_llff_test)
#include <gtest/gtest.h>

#include <cstdio>

#include "plugins/renderer_nerf/build_map.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/llff.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

TEST(LlffFern, PosesConvertToOpenCvAxes) {
  NV_REQUIRE_SHARED(llff, "data/llff_fern");
  auto poses = ReadLlffPoses(llff + "/poses_bounds.npy");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 20u);
  const std::string dir = testkit::MakeTempDir("fern_map");
  LlffConvertOptions o;
  o.input_dir = llff;
  o.output_dir = dir;
  auto r = ConvertLlff(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->width, 252);
  EXPECT_EQ(r->height, 189);
  auto kf = LoadKeyframes(dir);
  ASSERT_TRUE(kf.ok()) << kf.status().ToString();
  // A forward-facing capture: every camera looks along roughly the same axis
  // and sees the scene in front of it (the LLFF near bound > 0 along +z).
  const Vec3 z0 = kf->frames[0].T_map_cam.R().col(2);
  for (const auto& f : kf->frames) {
    EXPECT_GT(f.T_map_cam.R().col(2).dot(z0), 0.9);
    EXPECT_NEAR(f.camera.fx() / f.camera.width(), (*poses)[0].f / (*poses)[0].w, 1e-9);
  }
  // The focal length scaled to 252 px wide.
  EXPECT_NEAR(kf->frames[0].camera.fx(), (*poses)[0].f * 252.0 / (*poses)[0].w, 1e-9);
}

TEST(LlffFern, TrainsOnSeventeenEvaluatesOnThree) {
  NV_REQUIRE_SHARED(llff, "data/llff_fern");
  const std::string dir = testkit::MakeTempDir("fern_train");
  LlffConvertOptions c;
  c.input_dir = llff;
  c.output_dir = dir;
  auto conv = ConvertLlff(c);
  ASSERT_TRUE(conv.ok()) << conv.status().ToString();
  NerfOptions o = *PresetOptions("default");
  o.scene.space = "ndc";
  o.scene.ndc_near = 0.75 * conv->near_min;
  o.train.holdout_every = 8;
  auto report = BuildNerfMap(dir, o, nullptr);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  std::printf(
      "LLFF fern (252x189, NDC): held-out PSNR %.2f dB, SSIM %.4f on %d frames, %d iterations, "
      "%.1f s\n",
      report->heldout.psnr, report->heldout.ssim, report->heldout.frames, report->iterations,
      report->train_seconds);
  EXPECT_EQ(report->heldout.frames, 3);
  EXPECT_EQ(report->train_frames, 17);
  EXPECT_GE(report->heldout.psnr, 20.0);
}

}  // namespace
}  // namespace nerfvins::nerf
