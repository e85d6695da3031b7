// Integration tests of libnerfvins_renderer_mesh.so, loaded through the plugin
// host: geometry (dot positions vs Camera::Project with distortion, depth vs
// the analytic plane), errors, build_map / load_map and the ABI contract.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "plugins/renderer_mesh/test_scene.h"
#include "server/plugin_host/conversions.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

namespace ts = mesh::test_scene;
namespace fs = std::filesystem;

// The D455 of the AR table dataset at 848x480, scaled to 424x240.
Camera D455Half() {
  Result<Camera> c =
      Camera::Create(848, 480, 416.85223429743274, 414.92069080087543, 421.02459311003213,
                     237.76180565241077, DistortionModel::kRadtan,
                     Vec4(-0.045761895748285604, 0.03423951132164367, -0.00040139057556727315,
                          0.000431371425853453));
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c->Scaled(0.5);
}

// ---------------------------------------------------------------------------
// The dot-plane scene: a 5 m x 3 m plane at z = 2 (world = camera at
// identity), texture 1000 x 600 texels (5 mm each) with a grid of dark dots.
// ---------------------------------------------------------------------------
constexpr int kTexW = 1000, kTexH = 600;
constexpr double kPlaneW = 5.0, kPlaneH = 3.0;
constexpr double kDotRadiusTexels = 7.0;
constexpr int kBackground = 210, kDot = 30;
const Vec3 kOrigin(-2.5, 1.5, 2.0);  // uv (0, 0): bottom-left of the texture
const Vec3 kEdgeU(kPlaneW, 0, 0);
const Vec3 kEdgeV(0, -kPlaneH, 0);  // texture "up" is world -y (image up)

struct Dot {
  double x_t, y_t;  // continuous texel coordinates (texel i spans [i, i+1))
  Vec3 p_world;
};

std::vector<Dot> Dots() {
  std::vector<Dot> dots;
  for (int j = 0; j < 8; ++j)
    for (int i = 0; i < 14; ++i) {
      Dot d;
      d.x_t = 40.37 + 70.0 * i;
      d.y_t = 38.61 + 75.0 * j;
      const double u = d.x_t / kTexW, v = 1.0 - d.y_t / kTexH;
      d.p_world = kOrigin + u * kEdgeU + v * kEdgeV;
      dots.push_back(d);
    }
  return dots;
}

cv::Mat DotTexture() {
  cv::Mat t(kTexH, kTexW, CV_8UC3, cv::Scalar::all(kBackground));
  for (const Dot& d : Dots()) {
    const int r = static_cast<int>(kDotRadiusTexels) + 2;
    for (int y = static_cast<int>(d.y_t) - r; y <= static_cast<int>(d.y_t) + r; ++y)
      for (int x = static_cast<int>(d.x_t) - r; x <= static_cast<int>(d.x_t) + r; ++x) {
        // Exact-ish coverage of the disk by 8x8 sub-samples of the texel.
        int in = 0;
        for (int sy = 0; sy < 8; ++sy)
          for (int sx = 0; sx < 8; ++sx) {
            const double px = x + (sx + 0.5) / 8.0 - d.x_t, py = y + (sy + 0.5) / 8.0 - d.y_t;
            in += px * px + py * py <= kDotRadiusTexels * kDotRadiusTexels;
          }
        const double a = in / 64.0;
        const uint8_t v = static_cast<uint8_t>(std::lround(kBackground + a * (kDot - kBackground)));
        t.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
      }
  }
  return t;
}

std::string WriteDotScene(const std::string& tag) {
  const std::string dir = testkit::MakeTempDir(tag);
  ts::Spec spec;
  spec.name = "dot_plane";
  spec.background_rgb = {0, 0, 0};
  ts::Mesh plane = ts::Quad("plane", kOrigin, kEdgeU, kEdgeV, 4, 3);
  plane.texture = DotTexture();
  plane.wrap = "clamp";
  spec.meshes.push_back(plane);
  EXPECT_TRUE(ts::WriteScene(dir, spec).ok());
  return dir;
}

PluginHostOptions BuildTreeOptions() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  return o;
}

std::unique_ptr<PluginRenderer> MeshRenderer(const std::string& config) {
  PluginHost host(BuildTreeOptions());
  Result<std::unique_ptr<PluginRenderer>> r = host.CreateRenderer("mesh", config);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? std::move(r).value() : nullptr;
}

/// Dark blobs in a grey image: intensity-weighted centroids (weights
/// kBackground - I) over each connected component's box grown by 3 px.
std::vector<Vec2> FindDots(const cv::Mat& rgb) {
  cv::Mat gray;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  cv::Mat bin = gray < 120, labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8);
  std::vector<Vec2> out;
  for (int k = 1; k < n; ++k) {
    if (stats.at<int>(k, cv::CC_STAT_AREA) < 4) continue;
    const int x0 = stats.at<int>(k, cv::CC_STAT_LEFT) - 3,
              y0 = stats.at<int>(k, cv::CC_STAT_TOP) - 3;
    const int x1 = x0 + stats.at<int>(k, cv::CC_STAT_WIDTH) + 6;
    const int y1 = y0 + stats.at<int>(k, cv::CC_STAT_HEIGHT) + 6;
    if (x0 < 0 || y0 < 0 || x1 > gray.cols || y1 > gray.rows) continue;  // cut by the border
    double sw = 0, sx = 0, sy = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const double w = std::max(0, kBackground - gray.at<uint8_t>(y, x));
        sw += w, sx += w * x, sy += w * y;
      }
    out.emplace_back(sx / sw, sy / sw);
  }
  return out;
}

/// Renders the dot scene at T_world_cam and checks every fully visible dot
/// against Camera::Project; returns the largest error (px).
double CheckDots(PluginRenderer& renderer, const SE3d& T_world_cam, const Camera& cam,
                 int min_dots) {
  Result<RenderedView> view = renderer.Render(T_world_cam, cam);
  EXPECT_TRUE(view.ok()) << view.status().ToString();
  if (!view.ok()) return 1e9;
  EXPECT_EQ(view->rgb.cols, cam.width());
  EXPECT_EQ(view->rgb.rows, cam.height());
  const std::vector<Vec2> found = FindDots(view->rgb);
  const SE3d T_cam_world = T_world_cam.inverse();
  int checked = 0;
  double max_err = 0, max_distortion_effect = 0;
  Camera pinhole = cam;
  Vec8 p = cam.params();
  p.tail<4>().setZero();
  pinhole.set_params(p);
  for (const Dot& d : Dots()) {
    const Vec3 p_cam = T_cam_world * d.p_world;
    Vec2 uv, uv_pin;
    if (!cam.Project(p_cam, &uv) || !cam.InImage(uv, 10.0)) continue;
    pinhole.Project(p_cam, &uv_pin);
    max_distortion_effect = std::max(max_distortion_effect, (uv - uv_pin).norm());
    double best = 1e9;
    for (const Vec2& f : found) best = std::min(best, (f - uv).norm());
    EXPECT_LT(best, 0.5) << "dot at texel (" << d.x_t << ", " << d.y_t << ") projects to ("
                         << uv.transpose() << ")";
    max_err = std::max(max_err, best);
    ++checked;
  }
  EXPECT_GE(checked, min_dots);
  // The test is only meaningful if ignoring the distortion would fail it.
  if (cam.model() != DistortionModel::kNone) {
    EXPECT_GT(max_distortion_effect, 1.0);
  }
  return max_err;
}

/// Checks depth against the analytic plane for every pixel: inside the plane
/// |depth - z| < 1e-4 m; outside it depth 0 and the background colour.
void CheckPlaneDepth(PluginRenderer& renderer, const SE3d& T_world_cam, const Camera& cam,
                     int* hits_out = nullptr, int* misses_out = nullptr) {
  Result<RenderedView> view = renderer.Render(T_world_cam, cam);
  ASSERT_TRUE(view.ok()) << view.status().ToString();
  ASSERT_EQ(view->depth.type(), CV_32FC1);
  const SE3d T_cam_world = T_world_cam.inverse();
  const Vec3 n_c = T_cam_world.R() * kEdgeU.cross(kEdgeV).normalized();
  const double d_c = n_c.dot(T_cam_world * kOrigin);
  int hits = 0, misses = 0;
  double max_err = 0;
  for (int v = 0; v < cam.height(); ++v)
    for (int u = 0; u < cam.width(); ++u) {
      Vec2 m;
      ASSERT_TRUE(cam.UndistortToNormalized(Vec2(u, v), &m));
      const Vec3 ray(m.x(), m.y(), 1.0);
      const double z = d_c / n_c.dot(ray);
      const Vec3 p_world = T_world_cam * (z * ray);
      const double a = (p_world - kOrigin).dot(kEdgeU) / kEdgeU.squaredNorm();
      const double b = (p_world - kOrigin).dot(kEdgeV) / kEdgeV.squaredNorm();
      const float got = view->depth.at<float>(v, u);
      const double margin = 2e-3;
      if (z > 0 && a > margin && a < 1 - margin && b > margin && b < 1 - margin) {
        ++hits;
        max_err = std::max(max_err, std::abs(got - z));
      } else if (!(z > 0) || a < -margin || a > 1 + margin || b < -margin || b > 1 + margin) {
        ++misses;
        EXPECT_EQ(got, 0.0f) << "pixel " << u << "," << v << " should see nothing";
        const cv::Vec3b c = view->rgb.at<cv::Vec3b>(v, u);
        EXPECT_EQ(c, cv::Vec3b(0, 0, 0));
      }
    }
  EXPECT_LT(max_err, 1e-4) << "max depth error (m)";
  EXPECT_GT(hits, 0);
  if (hits_out) *hits_out = hits;
  if (misses_out) *misses_out = misses;
}

std::vector<SE3d> TestPoses() {
  return {SE3d(), SE3d(ExpQuat(Vec3(0.12, -0.25, 0.08)), Vec3(0.3, -0.15, -0.4)),
          SE3d(ExpQuat(Vec3(-0.2, 0.35, -0.15)), Vec3(-0.4, 0.2, 0.3))};
}

TEST(RendererMesh, DotsAppearWhereCameraProjectPutsThemWithRadtanDistortion) {
  const std::string dir = WriteDotScene("dots");
  auto renderer = MeshRenderer("scene_dir: " + dir + "\nthreads: 2\n");
  ASSERT_TRUE(renderer);
  const Camera cam = D455Half();
  ASSERT_EQ(cam.width(), 424);
  ASSERT_EQ(cam.height(), 240);
  for (const SE3d& T : TestPoses()) {
    SCOPED_TRACE("pose t = " + std::to_string(T.p().x()) + "," + std::to_string(T.p().y()));
    const double err = CheckDots(*renderer, T, cam, 40);
    RecordProperty("max_dot_error_px", std::to_string(err));
    std::cout << "[ info ] max dot error " << err << " px\n";
  }
}

TEST(RendererMesh, DotsWithEquidistantFisheye) {
  const std::string dir = WriteDotScene("fisheye");
  auto renderer = MeshRenderer("scene_dir: " + dir + "\n");
  ASSERT_TRUE(renderer);
  const Camera cam =
      *Camera::Create(424, 240, 190.0, 190.0, 211.7, 119.2, DistortionModel::kEquidistant,
                      Vec4(-0.012, 0.004, -0.0011, 0.0002));
  const double err = CheckDots(*renderer, SE3d(), cam, 40);
  std::cout << "[ info ] max dot error (fisheye) " << err << " px\n";
}

TEST(RendererMesh, DepthMatchesTheAnalyticPlane) {
  const std::string dir = WriteDotScene("depth");
  auto renderer = MeshRenderer("scene_dir: " + dir + "\n");
  ASSERT_TRUE(renderer);
  const Camera cam = D455Half();
  for (const SE3d& T : TestPoses()) CheckPlaneDepth(*renderer, T, cam);
  // A pose that sees past the plane's edge: background where nothing is hit.
  int hits = 0, misses = 0;
  CheckPlaneDepth(*renderer, SE3d(ExpQuat(Vec3(0, 0.6, 0)), Vec3(1.5, 0, 0.5)), cam, &hits,
                  &misses);
  EXPECT_GT(misses, 1000);
  EXPECT_GT(hits, 1000);
}

TEST(RendererMesh, RenderedViewCarriesPoseAndCamera) {
  const std::string dir = WriteDotScene("view");
  auto renderer = MeshRenderer("scene_dir: " + dir + "\n");
  ASSERT_TRUE(renderer);
  EXPECT_EQ(renderer->name(), "mesh");
  EXPECT_EQ(renderer->info().version, "1.0.0");
  EXPECT_TRUE(renderer->info().has_build_map);
  const SE3d T = TestPoses()[1];
  Result<RenderedView> v = renderer->Render(T, D455Half());
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->rgb.type(), CV_8UC3);
  EXPECT_TRUE(v->T_map_rendered.isApprox(T, 1e-12));
  EXPECT_EQ(v->camera.params(), D455Half().params());
  // The copy outlives the next call.
  const cv::Mat first = v->rgb.clone();
  ASSERT_TRUE(renderer->Render(SE3d(), D455Half()).ok());
  EXPECT_EQ(cv::norm(first, v->rgb, cv::NORM_INF), 0.0);
}

TEST(RendererMesh, ConfigErrorsAreClear) {
  PluginHost host(BuildTreeOptions());
  struct Case {
    std::string yaml;
    StatusCode code;
    std::string expect;
  } cases[] = {
      {"threads: [1, 2]", StatusCode::kInvalidArgument, "threads: must be an integer"},
      {"threads: -1", StatusCode::kInvalidArgument, "threads must be in [0, 256]"},
      {"near_m: 0", StatusCode::kInvalidArgument, "near_m must be in (0, 100]"},
      {"texture_filter: cubic", StatusCode::kInvalidArgument, "texture_filter: must be trilinear"},
      {"bogus_key: 1", StatusCode::kInvalidArgument, "unknown key 'bogus_key'"},
      {"{ threads: [", StatusCode::kInvalidArgument, "invalid YAML"},
      {"- 1\n- 2", StatusCode::kInvalidArgument, "must be a YAML mapping"},
      {"scene_dir: /nonexistent/nerfvins_scene", StatusCode::kNotFound,
       "/nonexistent/nerfvins_scene/scene.yaml"},
  };
  for (const auto& c : cases) {
    Result<std::unique_ptr<PluginRenderer>> r = host.CreateRenderer("mesh", c.yaml);
    ASSERT_FALSE(r.ok()) << c.yaml;
    EXPECT_EQ(r.status().code(), c.code) << r.status().ToString();
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find("renderer plugin 'mesh'"), std::string::npos);
    EXPECT_NE(r.status().message().find("create failed"), std::string::npos);
  }
}

TEST(RendererMesh, BadSceneNamesTheKeyPath) {
  const std::string dir = WriteDotScene("badscene");
  {
    std::ofstream f(dir + "/scene.yaml", std::ios::app);
    f << "    textur: textures/plane.png\n";  // a typo inside meshes[0]
  }
  PluginHost host(BuildTreeOptions());
  Result<std::unique_ptr<PluginRenderer>> r = host.CreateRenderer("mesh", "scene_dir: " + dir);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("meshes[0].textur: unknown key"), std::string::npos)
      << r.status().message();
}

TEST(RendererMesh, RenderErrorsAreClearAndDoNotBreakTheInstance) {
  auto renderer = MeshRenderer("threads: 1");
  ASSERT_TRUE(renderer);
  Result<RenderedView> v = renderer->Render(SE3d(), D455Half());
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(v.status().message().find("no scene loaded"), std::string::npos)
      << v.status().message();
  EXPECT_NE(v.status().message().find("renderer plugin 'mesh'"), std::string::npos);
  EXPECT_NE(v.status().message().find(": render: "), std::string::npos);

  Status s = renderer->LoadMap("/nonexistent/map");
  EXPECT_EQ(s.code(), StatusCode::kNotFound) << s.ToString();
  EXPECT_NE(s.message().find("/nonexistent/map/scene/scene.yaml"), std::string::npos)
      << s.message();

  const std::string dir = WriteDotScene("recover");
  ASSERT_TRUE(renderer->Configure("scene_dir: " + dir).ok());
  // Invalid cameras.
  v = renderer->Render(SE3d(), Camera());
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(v.status().message().find("camera.width"), std::string::npos) << v.status().message();
  Camera bad = D455Half();
  Vec8 p = bad.params();
  p[0] = -5.0;
  bad.set_params(p);
  v = renderer->Render(SE3d(), bad);
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.status().message().find("camera.fx must be finite and > 0"), std::string::npos)
      << v.status().message();
  p = D455Half().params();
  p[5] = std::numeric_limits<double>::quiet_NaN();
  bad.set_params(p);
  v = renderer->Render(SE3d(), bad);
  EXPECT_EQ(v.status().code(), StatusCode::kInvalidArgument) << v.status().ToString();
  // A bad configure leaves the instance as it was.
  EXPECT_EQ(renderer->Configure("near_m: -1").code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(renderer->Configure("scene_dir: /nonexistent/x").code(), StatusCode::kNotFound);
  EXPECT_TRUE(renderer->Render(SE3d(), D455Half()).ok());
}

TEST(RendererMesh, BuildMapCopiesTheSceneAndLoadMapRendersIt) {
  const std::string dataset = testkit::MakeTempDir("dataset");
  const std::string scene_src = WriteDotScene("src");
  fs::copy(scene_src, fs::path(dataset) / "scene", fs::copy_options::recursive);
  const std::string map_dir = testkit::MakeTempDir("map");
  PluginHost host(BuildTreeOptions());

  BuildMapRequest req;
  req.map_dir = map_dir;
  req.dataset_dir = dataset;
  std::vector<double> fractions;
  req.progress = [&](double f, const std::string& msg) {
    EXPECT_FALSE(msg.empty());
    fractions.push_back(f);
    return true;
  };
  Result<std::string> metrics = host.BuildMap("mesh", req);
  ASSERT_TRUE(metrics.ok()) << metrics.status().ToString();
  const YAML::Node m = YAML::Load(*metrics);
  EXPECT_EQ(m["renderer"].as<std::string>(), "mesh");
  EXPECT_EQ(m["model_file"].as<std::string>(), "scene/scene.yaml");
  EXPECT_EQ(m["scene_triangles"].as<int>(), 24);
  EXPECT_EQ(m["scene_files_copied"].as<int>(), 3);
  ASSERT_FALSE(fractions.empty());
  EXPECT_DOUBLE_EQ(fractions.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(fractions.begin(), fractions.end()));
  EXPECT_TRUE(fs::is_regular_file(fs::path(map_dir) / "scene" / "scene.yaml"));

  // The map is self-contained: delete the dataset, load the map, compare.
  auto direct = MeshRenderer("scene_dir: " + scene_src);
  fs::remove_all(dataset);
  auto from_map = MeshRenderer("");
  ASSERT_TRUE(direct && from_map);
  ASSERT_TRUE(from_map->LoadMap(map_dir).ok());
  const SE3d T = TestPoses()[2];
  Result<RenderedView> a = direct->Render(T, D455Half());
  Result<RenderedView> b = from_map->Render(T, D455Half());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(cv::norm(a->rgb, b->rgb, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a->depth, b->depth, cv::NORM_INF), 0.0);

  // Building again over an existing map replaces the scene.
  req.dataset_dir = "";
  req.config_yaml = "scene_dir: " + scene_src;
  EXPECT_TRUE(host.BuildMap("mesh", req).ok());
}

TEST(RendererMesh, BuildMapErrors) {
  PluginHost host(BuildTreeOptions());
  const std::string empty_dataset = testkit::MakeTempDir("empty");
  BuildMapRequest req;
  req.map_dir = testkit::MakeTempDir("map");
  req.dataset_dir = empty_dataset;
  Result<std::string> r = host.BuildMap("mesh", req);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find(empty_dataset + "/scene"), std::string::npos)
      << r.status().message();

  req.dataset_dir = "";
  r = host.BuildMap("mesh", req);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();

  // Cancelled from the progress callback.
  const std::string dataset = testkit::MakeTempDir("dataset");
  fs::copy(WriteDotScene("src2"), fs::path(dataset) / "scene", fs::copy_options::recursive);
  req.dataset_dir = dataset;
  req.progress = [](double f, const std::string&) { return f < 0.5; };
  r = host.BuildMap("mesh", req);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kCancelled) << r.status().ToString();

  req.progress = nullptr;
  req.config_yaml = "unknown_option: 3";
  r = host.BuildMap("mesh", req);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
  EXPECT_NE(r.status().message().find("unknown key 'unknown_option'"), std::string::npos);
}

TEST(RendererMesh, KeepsThePluginAbiContract) {
  const std::string dir = WriteDotScene("contract");
  testkit::RendererContractOptions o;
  o.valid_config_yaml = "scene_dir: " + dir + "\nthreads: 2\n";
  o.camera = ToNvCamera(D455Half());
  o.pose = ToNvPose(TestPoses()[1]);
  o.expects_depth = true;
  testkit::ExpectRendererContract(testkit::PluginDir() + "/libnerfvins_renderer_mesh.so", "mesh",
                                  o);
}

}  // namespace
}  // namespace nerfvins
