// nerfvins-map as a library: build a map from a tiny ASL dataset with the
// keyframe renderer (and, with the simulator, with the mesh renderer), then
// render and info; transforms.json poses checked against the ground truth.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "nerfvins/sdk/map_folder.h"
#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"
#include "tools/map/run_map.h"
#include "tools/map/test_dataset.h"

#ifdef NERFVINS_MAP_TEST_HAS_SIM
#include "tools/sim/ar_table_scene.h"
#include "tools/sim/sim.h"
#endif

namespace nerfvins::map {
namespace {

namespace fs = std::filesystem;

MapBuildOptions Options(const std::string& dataset, const std::string& out,
                        const std::string& renderer = "keyframe") {
  MapBuildOptions o;
  o.dataset_dir = dataset;
  o.out_dir = out;
  o.renderer = renderer;
  o.plugin_dirs = {testkit::PluginDir()};
  o.progress = true;
  return o;
}

struct Built {
  testing::TinyDataset data;
  std::string dataset, map;
  MapBuildSummary summary;
};

/// The tiny dataset (60 frames) and a keyframe map of it (target 20).
const Built& KeyframeMap() {
  static const Built built = [] {
    Built b;
    b.dataset = testkit::MakeTempDir("map_tiny_dataset");
    b.data = *testing::WriteTinyDataset(b.dataset);
    b.map = testkit::MakeTempDir("map_tiny_keyframe") + "/map";
    MapBuildOptions o = Options(b.dataset, b.map);
    o.target_count = 20;
    std::ostringstream out, log;
    auto s = RunMapBuild(o, out, log);
    EXPECT_TRUE(s.ok()) << s.status().ToString() << "\n" << log.str();
    if (s.ok()) b.summary = *s;
    return b;
  }();
  return built;
}

TEST(MapBuild, KeyframeMapFromGroundTruth) {
  const Built& b = KeyframeMap();
  ASSERT_GT(b.summary.keyframes, 0);
  EXPECT_EQ(b.summary.dataset_frames, 60);
  EXPECT_EQ(b.summary.frames_with_pose, 60);
  EXPECT_LE(b.summary.keyframes, 20);
  EXPECT_GE(b.summary.keyframes, 15);
  EXPECT_EQ(b.summary.renderer_name, "keyframe");
  EXPECT_TRUE(b.summary.model_file.empty());

  // transforms.json: poses = T_world_imu(t_cam + offset) * T_imu_cam from the
  // ground truth file, camera = the calibration camera.
  auto t = ReadTransformsJson(b.map + "/transforms.json");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(static_cast<int>(t->frames.size()), b.summary.keyframes);
  EXPECT_EQ(t->camera.params(), b.data.camera.params());
  auto data = ReadAslDataset(b.dataset);
  ASSERT_TRUE(data.ok());
  const auto& gt = data->groundtruth;
  const int64_t offset = SecToNs(b.data.time_offset_s);
  std::set<int64_t> stamps(b.data.frame_stamps_ns.begin(), b.data.frame_stamps_ns.end());
  for (const MapFrame& f : t->frames) {
    ASSERT_TRUE(stamps.count(f.timestamp_ns)) << f.timestamp_ns;
    const int64_t t_imu = f.timestamp_ns + offset;
    size_t j = 0;
    while (j + 1 < gt.size() && gt[j + 1].t_ns <= t_imu) ++j;
    ASSERT_LT(j + 1, gt.size());
    const double a = static_cast<double>(t_imu - gt[j].t_ns) / (gt[j + 1].t_ns - gt[j].t_ns);
    const Quat q = gt[j].T_world_imu.q().slerp(a, gt[j + 1].T_world_imu.q());
    const Vec3 p = (1 - a) * gt[j].T_world_imu.p() + a * gt[j + 1].T_world_imu.p();
    const SE3d expected = SE3d(q, p) * b.data.T_imu_cam;
    EXPECT_LT((f.T_map_cam.p() - expected.p()).norm(), 1e-9);
    EXPECT_LT(f.T_map_cam.q().angularDistance(expected.q()), 1e-9);
    // And within interpolation error of the analytic trajectory.
    const SE3d analytic = testing::TinyTrajectory(t_imu, b.data.t0_ns) * b.data.T_imu_cam;
    EXPECT_LT((f.T_map_cam.p() - analytic.p()).norm(), 1e-5);
    // The image is the dataset frame, as RGB with equal channels.
    const cv::Mat img = cv::imread(b.map + "/" + f.file_path, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(img.type(), CV_8UC3) << f.file_path;
    const cv::Mat src =
        cv::imread(b.dataset + "/mav0/cam0/data/" + std::to_string(f.timestamp_ns) + ".png",
                   cv::IMREAD_GRAYSCALE);
    cv::Mat ch[3];
    cv::split(img, ch);
    EXPECT_EQ(cv::norm(ch[1], src, cv::NORM_INF), 0.0);
  }
  // The JSON matrix is T_map_cam * diag(1, -1, -1, 1) (OpenGL axes).
  nlohmann::json j;
  std::ifstream(b.map + "/transforms.json") >> j;
  const SE3d T0 = t->frames[0].T_map_cam;
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(j["frames"][0]["transform_matrix"][c][1].get<double>(), -T0.R()(c, 1), 1e-15);
  ASSERT_TRUE(j.contains("nerfvins_scene_bounds"));
  EXPECT_LE(j["nerfvins_scene_bounds"]["min"][0].get<double>(), T0.p().x() - 1.5 + 1e-12);

  // map.yaml.
  auto y = ReadMapYaml(b.map + "/map.yaml");
  ASSERT_TRUE(y.ok()) << y.status().ToString();
  EXPECT_EQ(y->name, "map");
  EXPECT_EQ(y->renderer_name, "keyframe");
  EXPECT_EQ(y->keyframe_count, b.summary.keyframes);
  EXPECT_EQ(y->keyframe_source, "gt");
  EXPECT_TRUE(y->model_file.empty());
  EXPECT_EQ(y->build["keyframes_checked"].as<int>(), b.summary.keyframes);
  EXPECT_EQ(y->build["keyframe_selection"]["target_count"].as<int>(), 20);
  EXPECT_TRUE(y->build["build_map_seconds"]);
}

TEST(MapBuild, RenderAndInfoOfAKeyframeMap) {
  const Built& b = KeyframeMap();
  ASSERT_GT(b.summary.keyframes, 3);
  auto t = ReadTransformsJson(b.map + "/transforms.json");
  ASSERT_TRUE(t.ok());
  const std::string dir = testkit::MakeTempDir("map_render_kf");
  MapRenderOptions r;
  r.map_dir = b.map;
  r.plugin_dirs = {testkit::PluginDir()};
  r.T_map_cam = t->frames[3].T_map_cam * SE3d::Translation(Vec3(0.02, 0, 0));
  r.out_path = dir + "/kf.png";
  std::ostringstream out;
  auto v = RunMapRender(r, out);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->T_map_rendered.isApprox(t->frames[3].T_map_cam, 1e-9));
  const cv::Mat written = cv::imread(r.out_path, cv::IMREAD_COLOR);
  const cv::Mat stored = cv::imread(b.map + "/" + t->frames[3].file_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(written.empty());
  EXPECT_EQ(cv::norm(written, stored, cv::NORM_INF), 0.0);
  EXPECT_NE(out.str().find("T_map_rendered"), std::string::npos);
  // Another size.
  r.width = 64;
  auto small = RunMapRender(r, out);
  ASSERT_TRUE(small.ok());
  EXPECT_EQ(small->rgb.cols, 64);
  EXPECT_EQ(small->rgb.rows, 48);
  // The keyframe baseline has no depth.
  r.depth_out_path = dir + "/d.png";
  auto d = RunMapRender(r, out);
  EXPECT_EQ(d.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(d.status().message().find("no depth"), std::string::npos);

  std::ostringstream info;
  auto rep = RunMapInfo(b.map, info);
  ASSERT_TRUE(rep.ok()) << rep.status().ToString();
  EXPECT_EQ(rep->keyframes_transforms, b.summary.keyframes);
  EXPECT_FALSE(rep->has_model);
  EXPECT_NE(info.str().find("renderer:     keyframe"), std::string::npos) << info.str();
  EXPECT_NE(info.str().find("keyframes_checked"), std::string::npos) << info.str();
  EXPECT_NE(info.str().find("bounds:"), std::string::npos);
}

TEST(MapBuild, PosesFromATumFileResolutionAndForce) {
  const Built& b = KeyframeMap();
  // IMU poses as a TUM file (what a VIO run writes): the same keyframe poses.
  auto data = ReadAslDataset(b.dataset);
  ASSERT_TRUE(data.ok());
  std::vector<StampedPose> tum;
  for (const auto& g : data->groundtruth) {
    StampedPose p;
    p.t_s = NsToSec(g.t_ns);
    p.T_world_body = g.T_world_imu;
    tum.push_back(p);
  }
  const std::string dir = testkit::MakeTempDir("map_tum");
  ASSERT_TRUE(WriteTumTrajectory(dir + "/vio.txt", tum).ok());
  MapBuildOptions o = Options(b.dataset, dir + "/map");
  o.target_count = 20;
  o.poses = dir + "/vio.txt";
  o.width = 64;
  o.height = 48;
  o.progress = false;
  std::ostringstream out, log;
  auto s = RunMapBuild(o, out, log);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(log.str().empty()) << "progress off";
  auto t = ReadTransformsJson(dir + "/map/transforms.json");
  auto ref = ReadTransformsJson(b.map + "/transforms.json");
  ASSERT_TRUE(t.ok() && ref.ok());
  ASSERT_EQ(t->frames.size(), ref->frames.size());
  for (size_t i = 0; i < t->frames.size(); ++i) {
    EXPECT_EQ(t->frames[i].timestamp_ns, ref->frames[i].timestamp_ns);
    // TUM stores seconds with ~ns resolution and 9+ digits.
    EXPECT_LT((t->frames[i].T_map_cam.p() - ref->frames[i].T_map_cam.p()).norm(), 1e-6);
  }
  EXPECT_EQ(t->camera.width(), 64);
  EXPECT_EQ(t->camera.height(), 48);
  EXPECT_NEAR(t->camera.fx(), b.data.camera.fx() * 0.5, 1e-12);
  const cv::Mat img = cv::imread(dir + "/map/" + t->frames[0].file_path);
  EXPECT_EQ(img.cols, 64);
  auto y = ReadMapYaml(dir + "/map/map.yaml");
  ASSERT_TRUE(y.ok());
  EXPECT_EQ(y->keyframe_source, fs::absolute(dir + "/vio.txt").lexically_normal().string());

  // An existing map is not overwritten without force.
  auto again = RunMapBuild(o, out, log);
  EXPECT_EQ(again.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(again.status().message().find("--force"), std::string::npos);
  o.force = true;
  o.width = o.height = 0;
  o.scale = 0.25;
  auto forced = RunMapBuild(o, out, log);
  ASSERT_TRUE(forced.ok()) << forced.status().ToString();
  EXPECT_EQ(forced->camera.width(), 32);
}

TEST(MapBuild, ClearErrors) {
  const Built& b = KeyframeMap();
  const std::string dir = testkit::MakeTempDir("map_errors");
  std::ostringstream out, log;
  auto missing = RunMapBuild(Options("/nonexistent/dataset", dir + "/a"), out, log);
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/dataset"), std::string::npos);

  auto unknown = RunMapBuild(Options(b.dataset, dir + "/b", "gaussian"), out, log);
  EXPECT_EQ(unknown.status().code(), StatusCode::kNotFound);
  EXPECT_NE(unknown.status().message().find("unknown renderer 'gaussian'"), std::string::npos);
  EXPECT_NE(unknown.status().message().find("keyframe"), std::string::npos)
      << "lists the available renderers: " << unknown.status().message();

  // No ground truth.
  const std::string nogt = testkit::MakeTempDir("map_nogt");
  testing::TinyDatasetOptions to;
  to.frames = 5;
  to.write_groundtruth = false;
  ASSERT_TRUE(testing::WriteTinyDataset(nogt, to).ok());
  auto g = RunMapBuild(Options(nogt, dir + "/c"), out, log);
  EXPECT_EQ(g.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(g.status().message().find("--poses"), std::string::npos) << g.status().message();

  // No calibration.
  const std::string nocal = testkit::MakeTempDir("map_nocal");
  to.write_groundtruth = true;
  to.write_calibration = false;
  ASSERT_TRUE(testing::WriteTinyDataset(nocal, to).ok());
  auto c = RunMapBuild(Options(nocal, dir + "/d"), out, log);
  EXPECT_EQ(c.status().code(), StatusCode::kNotFound);
  EXPECT_NE(c.status().message().find("--calib"), std::string::npos) << c.status().message();

  // A plugin error keeps the plugin's message: the mesh renderer needs the
  // dataset's scene/ folder, which the tiny dataset has not.
  auto mesh = RunMapBuild(Options(b.dataset, dir + "/e", "mesh"), out, log);
  ASSERT_FALSE(mesh.ok());
  EXPECT_NE(mesh.status().message().find("scene"), std::string::npos) << mesh.status().message();
  EXPECT_NE(mesh.status().message().find("renderer plugin 'mesh'"), std::string::npos)
      << mesh.status().message();

  // Bad option combinations.
  MapBuildOptions o = Options(b.dataset, dir + "/f");
  o.scale = 0.5;
  o.width = 10;
  o.height = 10;
  EXPECT_EQ(RunMapBuild(o, out, log).status().code(), StatusCode::kInvalidArgument);
  o = Options(b.dataset, dir + "/f");
  o.target_count = 0;
  EXPECT_EQ(RunMapBuild(o, out, log).status().code(), StatusCode::kInvalidArgument);
  // A calibration that does not match the images.
  o = Options(b.dataset, dir + "/g");
  CameraCalibration wrong;
  wrong.camera = b.data.camera.Scaled(2.0);
  wrong.T_imu_cam = b.data.T_imu_cam;
  ASSERT_TRUE(WriteKalibrCamchain(dir + "/wrong.yaml", wrong).ok());
  o.calib_path = dir + "/wrong.yaml";
  auto w = RunMapBuild(o, out, log);
  EXPECT_EQ(w.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(w.status().message().find("128x96"), std::string::npos) << w.status().message();

  // render / info of something that is not a map.
  MapRenderOptions r;
  r.map_dir = dir;
  r.out_path = dir + "/x.png";
  EXPECT_EQ(RunMapRender(r, out).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(RunMapInfo(dir, out).status().code(), StatusCode::kNotFound);
}

#ifdef NERFVINS_MAP_TEST_HAS_SIM

/// A 3 s orbit around the AR table, camera = IMU frame, 10 Hz, 160x120.
struct SimRun {
  std::string dataset;
  bool ok = false;
  std::string error;
};

const SimRun& SimDataset() {
  static const SimRun run = [] {
    SimRun r;
    const std::string dir = testkit::MakeTempDir("map_sim");
    std::vector<StampedPose> traj;
    const Vec3 centre(sim::kOrbitCentreX, sim::kOrbitCentreY, 0.75);
    for (int i = 0; i <= 400; ++i) {
      const double t = 0.01 * i, a = 0.3 * t;
      const Vec3 p = centre + Vec3(1.6 * std::cos(a), 1.6 * std::sin(a), 0.65);
      const Vec3 z = (centre - p).normalized();
      const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();
      const Vec3 y = z.cross(x);
      Mat3 R;
      R << x, y, z;
      StampedPose s;
      s.t_s = 100.0 + t;
      s.T_world_body = SE3d(R, p);
      traj.push_back(s);
    }
    if (!WriteTumTrajectory(dir + "/orbit.txt", traj).ok()) return r;
    CameraCalibration calib;
    calib.camera = *Camera::Create(160, 120, 120.0, 120.0, 79.5, 59.5, DistortionModel::kRadtan,
                                   Vec4(-0.05, 0.01, 0.0, 0.0));
    ImuNoise noise;
    noise.gyro_noise_density = 1e-4;
    noise.gyro_random_walk = 1e-6;
    noise.accel_noise_density = 1e-3;
    noise.accel_random_walk = 1e-5;
    noise.rate_hz = 200.0;
    if (!WriteKalibrCamchain(dir + "/cam.yaml", calib).ok() ||
        !WriteKalibrImu(dir + "/imu.yaml", noise).ok())
      return r;
    sim::SimOptions o;
    o.trajectory_path = dir + "/orbit.txt";
    o.out_dir = dir + "/dataset";
    o.cam_calib_path = dir + "/cam.yaml";
    o.imu_calib_path = dir + "/imu.yaml";
    o.duration_s = 3.0;
    o.imu_rate_hz = 200.0;
    o.cam_rate_hz = 10.0;
    o.width = 160;
    o.height = 120;
    o.plugin_dirs = {testkit::PluginDir()};
    o.num_threads = 2;
    o.progress = false;
    auto s = sim::RunSim(o);
    if (!s.ok()) {
      r.error = s.status().ToString();
      return r;
    }
    r.dataset = o.out_dir;
    r.ok = true;
    return r;
  }();
  return run;
}

TEST(MapBuild, MeshMapFromTheSimulatorRendersItsKeyframes) {
  const SimRun& sim = SimDataset();
  ASSERT_TRUE(sim.ok) << "the simulator failed: " << sim.error;
  const std::string map = testkit::MakeTempDir("map_mesh") + "/mesh_map";
  MapBuildOptions o = Options(sim.dataset, map, "mesh");
  o.target_count = 8;
  std::ostringstream out, log;
  auto s = RunMapBuild(o, out, log);
  ASSERT_TRUE(s.ok()) << s.status().ToString() << "\n" << log.str();
  EXPECT_NE(log.str().find("build_map mesh"), std::string::npos)
      << "progress forwarded: " << log.str();
  EXPECT_GE(s->keyframes, 6);
  EXPECT_LE(s->keyframes, 8);
  EXPECT_EQ(s->model_file, "scene/scene.yaml");
  EXPECT_EQ(s->model_sha256.size(), 64u);
  auto y = ReadMapYaml(map + "/map.yaml");
  ASSERT_TRUE(y.ok()) << y.status().ToString();
  EXPECT_EQ(y->renderer_name, "mesh");
  EXPECT_EQ(y->model_file, "scene/scene.yaml");
  EXPECT_TRUE(y->build["scene_triangles"]) << "the renderer's metrics are merged";

  // Rendering a keyframe's pose reproduces the keyframe (both come from the
  // same mesh renderer; the pose differs by the ground-truth interpolation).
  auto t = ReadTransformsJson(map + "/transforms.json");
  ASSERT_TRUE(t.ok());
  const std::string dir = testkit::MakeTempDir("map_mesh_render");
  MapRenderOptions r;
  r.map_dir = map;
  r.plugin_dirs = {testkit::PluginDir()};
  r.T_map_cam = t->frames[2].T_map_cam;
  r.out_path = dir + "/view.png";
  r.depth_out_path = dir + "/depth.png";
  std::ostringstream rout;
  auto v = RunMapRender(r, rout);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->T_map_rendered.isApprox(r.T_map_cam, 1e-9)) << "mesh renders the asked pose";
  const cv::Mat view = cv::imread(r.out_path, cv::IMREAD_COLOR);
  const cv::Mat kf = cv::imread(map + "/" + t->frames[2].file_path, cv::IMREAD_COLOR);
  ASSERT_EQ(view.size(), kf.size());
  cv::Mat diff;
  cv::absdiff(view, kf, diff);
  const double mean_diff = cv::mean(diff)[0];
  EXPECT_LT(mean_diff, 1.0) << "mean |render - keyframe| in grey levels (measured: 0)";
  const cv::Mat depth = cv::imread(r.depth_out_path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16UC1);
  int plausible = 0;
  for (int yy = 0; yy < depth.rows; ++yy)
    for (int xx = 0; xx < depth.cols; ++xx) {
      const int mm = depth.at<uint16_t>(yy, xx);
      plausible += mm > 300 && mm < 8000;
    }
  EXPECT_GT(plausible, depth.rows * depth.cols * 9 / 10) << "the room is 0.3..8 m away";

  // info checks the model checksum, and notices a modified model.
  std::ostringstream info;
  auto ok = RunMapInfo(map, info);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_TRUE(ok->has_model);
  EXPECT_TRUE(ok->checksum_ok);
  EXPECT_NE(info.str().find("model_sha256: OK"), std::string::npos) << info.str();
  std::ofstream(map + "/scene/scene.yaml", std::ios::app) << "# edited\n";
  std::ostringstream info2;
  auto bad = RunMapInfo(map, info2);
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(info2.str().find("MISMATCH"), std::string::npos) << info2.str();
  // render refuses the modified map too (hosts verify the model before load_map),
  // naming the file and map.yaml's digest.
  auto refused = RunMapRender(r, rout);
  EXPECT_EQ(refused.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(refused.status().message().find("scene/scene.yaml' does not match its checksum"),
            std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find(ok->checksum_actual), std::string::npos)
      << refused.status().message();

  // The same dataset as a keyframe map: the baseline returns stored keyframes.
  const std::string kf_map = testkit::MakeTempDir("map_mesh_kf") + "/kf_map";
  MapBuildOptions k = Options(sim.dataset, kf_map, "keyframe");
  k.target_count = 8;
  auto ks = RunMapBuild(k, out, log);
  ASSERT_TRUE(ks.ok()) << ks.status().ToString();
  r.map_dir = kf_map;
  r.depth_out_path.clear();
  auto kv = RunMapRender(r, rout);
  ASSERT_TRUE(kv.ok());
  EXPECT_TRUE(kv->T_map_rendered.isApprox(t->frames[2].T_map_cam, 1e-9));
}

#endif  // NERFVINS_MAP_TEST_HAS_SIM

}  // namespace
}  // namespace nerfvins::map
