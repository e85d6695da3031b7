#include "plugins/renderer_nerf/keyframes.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "plugins/renderer_nerf/synthetic_scene.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

namespace fs = std::filesystem;

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

SyntheticSceneOptions Tiny() {
  SyntheticSceneOptions o;
  o.width = 24;
  o.height = 16;
  o.frames = 4;
  return o;
}

TEST(Keyframes, LoadsSyntheticMap) {
  const std::string dir = testkit::MakeTempDir("map");
  const SyntheticSceneOptions o = Tiny();
  ASSERT_TRUE(WriteSyntheticMap(dir, o).ok());
  auto set = LoadKeyframes(dir);
  ASSERT_TRUE(set.ok()) << set.status().ToString();
  ASSERT_EQ(set->frames.size(), 4u);
  EXPECT_TRUE(set->has_scene_bounds);
  const Keyframe& f = set->frames[2];
  EXPECT_EQ(f.rgb.cols, 24);
  EXPECT_EQ(f.rgb.rows, 16);
  EXPECT_EQ(f.rgb.type(), CV_8UC3);
  // The OpenGL <-> OpenCV axis flip round-trips to the pose that was written.
  EXPECT_TRUE(f.T_map_cam.isApprox(SyntheticPose(o, 2), 1e-9));
  EXPECT_EQ(f.camera.model(), DistortionModel::kRadtan);
  EXPECT_NEAR(f.camera.distortion()[0], -0.05, 1e-12);
  // Images are RGB: the pixel equals the renderer's RGB output.
  cv::Mat rgb;
  RenderSynthetic(f.T_map_cam, f.camera, &rgb);
  EXPECT_EQ(cv::norm(rgb, f.rgb, cv::NORM_INF), 0.0);
}

TEST(Keyframes, MissingTransforms) {
  const std::string dir = testkit::MakeTempDir("empty");
  const auto r = LoadKeyframes(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("transforms.json"), std::string::npos)
      << r.status().message();
}

TEST(Keyframes, BadJson) {
  const std::string dir = testkit::MakeTempDir("badjson");
  WriteText(dir + "/transforms.json", "{\"fl_x\": 100, \"frames\": [ {");
  const auto r = LoadKeyframes(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("invalid JSON"), std::string::npos) << r.status().message();
}

TEST(Keyframes, MissingImage) {
  const std::string dir = testkit::MakeTempDir("noimg");
  ASSERT_TRUE(WriteSyntheticMap(dir, Tiny()).ok());
  fs::remove(dir + "/images/000003.png");
  const auto r = LoadKeyframes(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("frames[3]"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("000003.png"), std::string::npos) << r.status().message();
  // Without images the folder still parses.
  EXPECT_TRUE(LoadKeyframes(dir, false).ok());
}

TEST(Keyframes, WrongImageSize) {
  const std::string dir = testkit::MakeTempDir("size");
  ASSERT_TRUE(WriteSyntheticMap(dir, Tiny()).ok());
  cv::imwrite(dir + "/images/000001.png", cv::Mat(10, 10, CV_8UC3, cv::Scalar(1, 2, 3)));
  const auto r = LoadKeyframes(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("10x10"), std::string::npos) << r.status().message();
}

TEST(Keyframes, FieldErrorsNameTheKey) {
  const std::string dir = testkit::MakeTempDir("keys");
  const std::string head = R"({"fl_x": 50, "cx": 12, "cy": 8, "w": 24, "h": 16, "frames": [)";
  WriteText(dir + "/transforms.json", head + R"({"file_path": "a.png"}]})");
  auto r = LoadKeyframes(dir, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("frames[0].transform_matrix: missing"), std::string::npos)
      << r.status().message();
  WriteText(
      dir + "/transforms.json",
      head + R"({"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]}]})");
  r = LoadKeyframes(dir, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("transform_matrix"), std::string::npos)
      << r.status().message();
  WriteText(
      dir + "/transforms.json",
      head +
          R"({"file_path": "a.png", "transform_matrix": [[2,0,0,0],[0,2,0,0],[0,0,2,0],[0,0,0,1]]}]})");
  r = LoadKeyframes(dir, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not orthonormal with det +1"), std::string::npos)
      << r.status().message();
  WriteText(dir + "/transforms.json",
            R"({"cx": 12, "cy": 8, "w": 24, "h": 16, "frames": [{"file_path": "a.png",
      "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  r = LoadKeyframes(dir, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("fl_x"), std::string::npos) << r.status().message();
  WriteText(dir + "/transforms.json", head + "]}");
  r = LoadKeyframes(dir, false);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("empty"), std::string::npos) << r.status().message();
}

TEST(Keyframes, FrameCamerasKeepTheTopLevelFocalLengths) {
  // The reader before the SDK's took fl_y := fl_x for frames without their own
  // intrinsics; a map's fl_y must reach training as written.
  const std::string dir = testkit::MakeTempDir("fl_y");
  WriteText(dir + "/transforms.json",
            R"({"fl_x": 50, "fl_y": 47.5, "cx": 12, "cy": 8, "w": 24, "h": 16, "frames": [
      {"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,-1,0,0],[0,0,-1,0],[0,0,0,1]]},
      {"file_path": "b.png", "fl_y": 46.0,
       "transform_matrix": [[1,0,0,0],[0,-1,0,0],[0,0,-1,0],[0,0,0,1]]}]})");
  auto r = LoadKeyframes(dir, false);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_DOUBLE_EQ(r->frames[0].camera.fx(), 50.0);
  EXPECT_DOUBLE_EQ(r->frames[0].camera.fy(), 47.5);
  EXPECT_DOUBLE_EQ(r->frames[1].camera.fx(), 50.0);
  EXPECT_DOUBLE_EQ(r->frames[1].camera.fy(), 46.0);
}

TEST(Keyframes, BearingsMatchCamera) {
  const Camera cam = SyntheticCamera(Tiny());
  const BearingTable t = ComputeBearings(cam);
  ASSERT_TRUE(t.Matches(cam));
  for (int v = 0; v < cam.height(); v += 5)
    for (int u = 0; u < cam.width(); u += 7) {
      const float* b = &t.xyz[3 * (v * cam.width() + u)];
      Vec2 uv;
      ASSERT_TRUE(cam.Project(Vec3(b[0], b[1], b[2]), &uv));
      EXPECT_NEAR(uv.x(), u, 1e-3);
      EXPECT_NEAR(uv.y(), v, 1e-3);
    }
  EXPECT_FALSE(t.Matches(cam.Scaled(0.5)));
}

}  // namespace
}  // namespace nerfvins::nerf
