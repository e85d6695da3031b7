// The keyframe renderer as the server loads it: the ABI contract kit and the
// plugin host's Renderer adapter on a small synthetic map folder.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nerfvins/sdk/map_folder.h"
#include "server/plugin_host/conversions.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

constexpr int kW = 64, kH = 48;

Camera MapCamera() {
  return *Camera::Create(kW, kH, 50.0, 50.0, 31.5, 23.5, DistortionModel::kRadtan,
                         Vec4(-0.05, 0.01, 0.0, 0.0));
}

/// Keyframe i on a circle of radius 2 around the origin, looking at the
/// centre (OpenCV axes), at height 1.
SE3d CirclePose(int i, int n) {
  const double a = 2.0 * 3.14159265358979323846 * i / n;
  const Vec3 p(2.0 * std::cos(a), 2.0 * std::sin(a), 1.0);
  const Vec3 z = (-p).normalized();                    // optical axis to the centre
  const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();  // right
  const Vec3 y = z.cross(x);                           // down
  Mat3 R;
  R << x, y, z;
  return SE3d(R, p);
}

/// A map folder of n keyframes; image i is a distinct pattern whose pixel
/// (0, 0) has R = 10 i.
std::string WriteMap(const std::string& tag, int n) {
  const std::string dir = testkit::MakeTempDir(tag);
  fs::create_directories(dir + "/images");
  const Camera c = MapCamera();
  json root = {{"camera_model", "OPENCV"},
               {"fl_x", c.fx()},
               {"fl_y", c.fy()},
               {"cx", c.cx()},
               {"cy", c.cy()},
               {"w", kW},
               {"h", kH},
               {"k1", -0.05},
               {"k2", 0.01},
               {"p1", 0.0},
               {"p2", 0.0},
               {"frames", json::array()}};
  for (int i = 0; i < n; ++i) {
    cv::Mat rgb(kH, kW, CV_8UC3);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(
            static_cast<uint8_t>(10 * i), static_cast<uint8_t>(4 * x), static_cast<uint8_t>(5 * y));
    cv::Mat bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    char name[32];
    std::snprintf(name, sizeof(name), "images/%06d.png", i);
    cv::imwrite(dir + "/" + name, bgr);
    const Mat4 M = map::GlMatrixFromPose(CirclePose(i, n));
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
    root["frames"].push_back({{"file_path", name},
                              {"transform_matrix", rows},
                              {"timestamp_ns", 1000000 * i},
                              {"index", i}});
  }
  std::ofstream(dir + "/transforms.json") << root.dump(2);
  return dir;
}

PluginHost Host() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  return PluginHost(o);
}

TEST(KeyframeRenderer, KeepsTheAbiContract) {
  const std::string map = WriteMap("kf_contract", 12);
  testkit::RendererContractOptions o;
  o.valid_config_yaml = "cache_size: 2\n";
  o.map_dir = map;
  o.camera = ToNvCamera(MapCamera());
  const SE3d T = CirclePose(3, 12);
  o.pose = {T.q().x(), T.q().y(), T.q().z(), T.q().w(), T.p().x(), T.p().y(), T.p().z()};
  o.expects_depth = false;
  o.output_matches_camera = true;
  testkit::ExpectRendererContract(testkit::PluginDir() + "/libnerfvins_renderer_keyframe.so",
                                  "keyframe", o);
}

TEST(KeyframeRenderer, ReturnsTheNearestKeyframeWithItsOwnPose) {
  const int n = 12;
  const std::string map = WriteMap("kf_render", n);
  const PluginHost host = Host();
  auto r = host.CreateRenderer("keyframe");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ((*r)->name(), "keyframe");
  ASSERT_TRUE((*r)->LoadMap(map).ok());

  // 10 cm beside keyframe 5 and slightly rotated: keyframe 5 comes back, with
  // keyframe 5's pose (not the asked one) and camera, and no depth.
  const SE3d T_kf = CirclePose(5, n);
  const SE3d T_asked = T_kf * SE3d(ExpQuat(Vec3(0.0, 0.05, 0.0)), Vec3(0.10, 0.0, 0.0));
  auto v = (*r)->Render(T_asked, MapCamera());
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->rgb.cols, kW);
  EXPECT_EQ(v->rgb.rows, kH);
  EXPECT_TRUE(v->depth.empty());
  EXPECT_EQ(v->rgb.at<cv::Vec3b>(0, 0)[0], 50) << "keyframe 5 has R = 50";
  EXPECT_EQ(v->rgb.at<cv::Vec3b>(10, 20), cv::Vec3b(50, 80, 50));
  EXPECT_TRUE(v->T_map_rendered.isApprox(T_kf, 1e-9));
  EXPECT_FALSE(v->T_map_rendered.isApprox(T_asked, 1e-3));
  EXPECT_EQ(v->camera.params(), MapCamera().params());

  // Every keyframe pose returns itself.
  for (int i = 0; i < n; ++i) {
    auto w = (*r)->Render(CirclePose(i, n), MapCamera());
    ASSERT_TRUE(w.ok());
    EXPECT_EQ(w->rgb.at<cv::Vec3b>(0, 0)[0], 10 * i);
  }

  // Another size: the keyframe resized, and the intrinsics actually used.
  Camera half = MapCamera().Resized(kW / 2, kH / 2);
  auto h = (*r)->Render(T_asked, half);
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(h->rgb.cols, kW / 2);
  EXPECT_EQ(h->rgb.rows, kH / 2);
  EXPECT_EQ(h->rgb.at<cv::Vec3b>(5, 5)[0], 50);
  EXPECT_NEAR(h->camera.fx(), MapCamera().Resized(kW / 2, kH / 2).fx(), 1e-12);
  EXPECT_NEAR(h->camera.cx(), (MapCamera().cx() + 0.5) * 0.5 - 0.5, 1e-12);
  // Asked intrinsics other than the size are not honoured: the result says so.
  Camera odd =
      *Camera::Create(kW, kH, 80.0, 80.0, 30.0, 20.0, DistortionModel::kNone, Vec4::Zero());
  auto o = (*r)->Render(T_kf, odd);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->camera.params(), MapCamera().params());
}

TEST(KeyframeRenderer, WeightsEligibilityAndCache) {
  const int n = 8;
  const std::string map = WriteMap("kf_weights", n);
  const PluginHost host = Host();
  // Looking away from every keyframe's direction by more than max_angle_deg.
  auto r =
      host.CreateRenderer("keyframe", "map_dir: " + map + "\nmax_angle_deg: 20\ncache_size: 1\n");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const SE3d T0 = CirclePose(0, n);
  const SE3d away = T0 * SE3d::Rotation(ExpQuat(Vec3(0.0, 3.14159265358979323846 / 2, 0.0)));
  auto v = (*r)->Render(away, MapCamera());
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kNotFound);
  EXPECT_NE(v.status().message().find("no keyframe within max_angle_deg"), std::string::npos)
      << v.status().message();
  // A one-image cache alternating between keyframes still returns the right ones.
  for (int k = 0; k < 6; ++k) {
    const int i = (k % 2) ? 2 : 6;
    auto w = (*r)->Render(CirclePose(i, n), MapCamera());
    ASSERT_TRUE(w.ok());
    EXPECT_EQ(w->rgb.at<cv::Vec3b>(0, 0)[0], 10 * i);
  }
  // Config errors name the key; configure is all-or-nothing.
  const Status bad = (*r)->Configure("rotation_weight: -2\n");
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("keyframe.rotation_weight"), std::string::npos) << bad.message();
  EXPECT_TRUE((*r)->Render(CirclePose(1, n), MapCamera()).ok());
  // No map: a clear precondition error.
  auto empty = host.CreateRenderer("keyframe");
  ASSERT_TRUE(empty.ok());
  auto nomap = (*empty)->Render(T0, MapCamera());
  EXPECT_EQ(nomap.status().code(), StatusCode::kFailedPrecondition);
  // preload decodes and checks every image at load time.
  cv::imwrite(map + "/images/000003.png", cv::Mat(5, 5, CV_8UC3, cv::Scalar(0, 0, 0)));
  auto pre = host.CreateRenderer("keyframe", "preload: true\n");
  ASSERT_TRUE(pre.ok());
  const Status load = (*pre)->LoadMap(map);
  EXPECT_EQ(load.code(), StatusCode::kDataLoss);
  EXPECT_NE(load.message().find("000003.png"), std::string::npos) << load.message();
}

TEST(KeyframeRenderer, BuildMapChecksTheKeyframesAndReportsMetrics) {
  const std::string map = WriteMap("kf_build", 10);
  const PluginHost host = Host();
  int calls = 0;
  double last = -1.0;
  BuildMapRequest req;
  req.map_dir = map;
  req.progress = [&](double f, const std::string&) {
    ++calls;
    EXPECT_GE(f, last);
    last = f;
    return true;
  };
  auto metrics = host.BuildMap("keyframe", req);
  ASSERT_TRUE(metrics.ok()) << metrics.status().ToString();
  EXPECT_GE(calls, 3);
  EXPECT_DOUBLE_EQ(last, 1.0);
  const YAML::Node m = YAML::Load(*metrics);
  EXPECT_EQ(m["renderer"].as<std::string>(), "keyframe");
  EXPECT_EQ(m["keyframes_checked"].as<int>(), 10);
  EXPECT_EQ(m["image_width"].as<int>(), kW);
  // Neighbours on a circle of radius 2 with 10 keyframes: 2 * 2 sin(pi / 10).
  EXPECT_NEAR(m["keyframe_spacing_median_m"].as<double>(), 4.0 * std::sin(3.14159265358979 / 10),
              1e-6);
  EXPECT_FALSE(m["model_file"]) << "the keyframe map has no model file";

  // Cancelled by the progress callback.
  req.progress = [](double, const std::string&) { return false; };
  auto cancelled = host.BuildMap("keyframe", req);
  EXPECT_EQ(cancelled.status().code(), StatusCode::kCancelled);
  // A broken image is reported by name.
  cv::imwrite(map + "/images/000007.png", cv::Mat(3, 3, CV_8UC3, cv::Scalar(1, 1, 1)));
  req.progress = nullptr;
  auto broken = host.BuildMap("keyframe", req);
  EXPECT_EQ(broken.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(broken.status().message().find("000007.png"), std::string::npos);
  // Unknown config keys are rejected.
  req.config_yaml = "trainig_steps: 5\n";
  EXPECT_EQ(host.BuildMap("keyframe", req).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace nerfvins
