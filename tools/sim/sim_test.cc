// Integration tests of the simulator: they render through the mesh renderer
// plugin (built in build/lib/nerfvins/plugins).
#include "tools/sim/sim.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::sim {
namespace {
namespace fs = std::filesystem;

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::set<std::string> FilesUnder(const std::string& dir) {
  std::set<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files.insert(fs::relative(e.path(), dir).string());
  return files;
}

SimOptions ShortRun(const std::string& traj, const std::string& out, double start, double dur) {
  SimOptions o;
  o.trajectory_path = traj;
  o.out_dir = out;
  o.cam_calib_path =
      testkit::SharedPath("data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  o.imu_calib_path = testkit::SharedPath("data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  o.start_s = start;
  o.duration_s = dur;
  o.plugin_dirs = {testkit::PluginDir()};
  o.progress = false;
  return o;
}

#define REQUIRE_MESH_PLUGIN()                                                     \
  ASSERT_TRUE(fs::exists(testkit::PluginDir() + "/libnerfvins_renderer_mesh.so")) \
      << "the mesh renderer plugin is not built in " << testkit::PluginDir()      \
      << " (build target nerfvins_renderer_mesh)"

TEST(Sim, MarkersAppearWhereTheCameraModelProjectsThem) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(calib_dir, "data/calib/ar_table_d455");
  REQUIRE_MESH_PLUGIN();
  const std::string out = testkit::MakeTempDir("markers");
  auto summary = RunSim(ShortRun(traj, out, 8.0, 10.0));
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();

  // Everything the check uses is read back from the output folder.
  auto calib = ReadKalibrCamchain(out + "/kalibr_imucam_chain.yaml");
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  const Camera& cam = calib->camera;
  ASSERT_EQ(cam.width(), 424);
  auto poses = ReadTumTrajectory(out + "/cam0_poses_tum.txt");
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  AslReadOptions ro;
  auto ds = ReadAslDataset(out, ro);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_EQ(ds->cam0.size(), poses->size());

  // A renderer of the same scene gives the depth, to skip occluded markers.
  PluginHostOptions host;
  host.search_dirs = {testkit::PluginDir()};
  auto renderer =
      CreateRendererPlugin("mesh", "scene_dir: \"" + out + "/scene\"\nthreads: 1\n", host);
  ASSERT_TRUE(renderer.ok()) << renderer.status().ToString();

  const std::vector<SceneMarker> markers = ArTableMarkers(SceneVariant::kDefault);
  int checked = 0;
  std::set<std::string> kinds;
  double sum_err = 0.0, max_err = 0.0;
  for (size_t i = 0; i < poses->size(); i += 2) {
    const SE3d& T_world_cam = (*poses)[i].T_world_body;
    const SE3d T_cam_world = T_world_cam.inverse();
    cv::Mat gray = cv::imread(ds->cam0[i].path, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty()) << ds->cam0[i].path;
    bool rendered = false;
    cv::Mat depth;
    for (const SceneMarker& m : markers) {
      const Vec3 p_cam = T_cam_world * m.p_world;
      Vec2 uv;
      if (!cam.Project(p_cam, &uv) || !cam.InImage(uv, 12.0)) continue;
      // Only views where cornerSubPix can locate the saddle: the checker
      // squares are >= 4.5 px across even in the foreshortened direction.
      const Vec3 to_cam = T_world_cam.p() - m.p_world;
      const double cos_view = m.normal_world.dot(to_cam.normalized());
      const double square_px = cam.fx() * 0.5 * m.size_m / p_cam.z();
      if (cos_view < 0.5 || square_px * cos_view < 4.5) continue;
      if (!rendered) {
        auto view = (*renderer)->Render(T_world_cam, cam);
        ASSERT_TRUE(view.ok()) << view.status().ToString();
        ASSERT_FALSE(view->depth.empty()) << "the mesh renderer returns depth";
        depth = view->depth;
        rendered = true;
      }
      // Visible (not occluded) when the rendered depth around it is the marker's.
      bool visible = true;
      for (int dy = -2; dy <= 2 && visible; dy += 2)
        for (int dx = -2; dx <= 2 && visible; dx += 2) {
          const float z = depth.at<float>(static_cast<int>(std::lround(uv.y())) + dy,
                                          static_cast<int>(std::lround(uv.x())) + dx);
          visible = std::abs(z - p_cam.z()) < 0.02;
        }
      if (!visible) continue;

      // Find the X-corner in the image, starting 1.6 px away from the projection.
      std::vector<cv::Point2f> corner = {
          cv::Point2f(static_cast<float>(uv.x() + 1.3), static_cast<float>(uv.y() - 0.9))};
      const int half = std::clamp(static_cast<int>(std::lround(0.45 * square_px)), 2, 5);
      cv::cornerSubPix(gray, corner, cv::Size(half, half), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-4));
      const Vec2 found(corner[0].x, corner[0].y);
      // It is the marker's saddle: on a circle around it the image is dark,
      // bright, dark, bright (4 transitions) with a strong contrast.
      std::vector<double> ring;
      for (int k = 0; k < 32; ++k) {
        const double ang = 2 * M_PI * k / 32;
        cv::Mat patch;
        cv::getRectSubPix(
            gray, cv::Size(1, 1),
            cv::Point2f(static_cast<float>(found.x() + 0.6 * square_px * std::cos(ang)),
                        static_cast<float>(found.y() + 0.6 * square_px * std::sin(ang))),
            patch);
        ring.push_back(patch.at<uchar>(0, 0));
      }
      const double lo = *std::min_element(ring.begin(), ring.end());
      const double hi = *std::max_element(ring.begin(), ring.end());
      int transitions = 0;
      for (int k = 0; k < 32; ++k)
        transitions += (ring[k] > 0.5 * (lo + hi)) != (ring[(k + 1) % 32] > 0.5 * (lo + hi));
      EXPECT_EQ(transitions, 4) << m.name << " frame " << i << ": no X-corner at the found point";
      EXPECT_GT(hi - lo, 80.0) << m.name << " frame " << i << ": no X-corner at the found point";
      const double err = (found - uv).norm();
      EXPECT_LT(err, 1.0) << m.name << " in frame " << i << ": projected (" << uv.transpose()
                          << "), found (" << found.transpose() << "), checker square " << square_px
                          << " px, window " << half << ", depth " << p_cam.z() << " m, cos(view) "
                          << cos_view;
      sum_err += err;
      max_err = std::max(max_err, err);
      ++checked;
      kinds.insert(m.name.substr(0, m.name.rfind('_')));
    }
  }
  std::printf("marker projection check: %d views, mean error %.3f px, max %.3f px, kinds:", checked,
              checked ? sum_err / checked : 0.0, max_err);
  for (const auto& k : kinds) std::printf(" %s", k.c_str());
  std::printf("\n");
  EXPECT_GE(checked, 15);
  EXPECT_GE(kinds.size(), 2u);
  // No systematic offset (e.g. a half-pixel convention error) either.
  EXPECT_LT(sum_err / std::max(1, checked), 0.25);
}

TEST(Sim, SameSeedGivesByteIdenticalOutputWhateverTheThreads) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(calib_dir, "data/calib/ar_table_d455");
  REQUIRE_MESH_PLUGIN();
  const std::string a = testkit::MakeTempDir("run_a");
  const std::string b = testkit::MakeTempDir("run_b");
  const std::string c = testkit::MakeTempDir("run_c");
  SimOptions oa = ShortRun(traj, a, 5.0, 1.0);
  oa.image_noise_sigma = 2.0;
  oa.initial_bias_gyro = Vec3(0.002, -0.001, 0.003);
  oa.num_threads = 2;
  SimOptions ob = oa;
  ob.out_dir = b;
  ob.num_threads = 1;
  SimOptions oc = oa;
  oc.out_dir = c;
  oc.seed = 99;
  auto ra = RunSim(oa);
  ASSERT_TRUE(ra.ok()) << ra.status().ToString();
  auto rb = RunSim(ob);
  ASSERT_TRUE(rb.ok()) << rb.status().ToString();
  auto rc = RunSim(oc);
  ASSERT_TRUE(rc.ok()) << rc.status().ToString();

  const std::set<std::string> files = FilesUnder(a);
  EXPECT_EQ(files, FilesUnder(b));
  int images = 0;
  for (const std::string& f : files) {
    EXPECT_TRUE(ReadBytes(fs::path(a) / f) == ReadBytes(fs::path(b) / f)) << f << " differs";
    images += f.size() > 4 && f.substr(f.size() - 4) == ".png" && f.rfind("mav0", 0) == 0;
  }
  EXPECT_EQ(images, ra->num_frames);
  // Another seed changes the noise (IMU and images) but not the scene.
  EXPECT_FALSE(ReadBytes(fs::path(a) / "mav0/imu0/data.csv") ==
               ReadBytes(fs::path(c) / "mav0/imu0/data.csv"));
  EXPECT_TRUE(ReadBytes(fs::path(a) / "scene/scene.yaml") ==
              ReadBytes(fs::path(c) / "scene/scene.yaml"));
  EXPECT_TRUE(ReadBytes(fs::path(a) / "cam0_poses_tum.txt") ==
              ReadBytes(fs::path(c) / "cam0_poses_tum.txt"));
}

TEST(Sim, WritesTheEurocLayoutWithConsistentStampsAndCalibration) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(cam_path, "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  NV_REQUIRE_SHARED(imu_path, "data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  REQUIRE_MESH_PLUGIN();
  const std::string out = testkit::MakeTempDir("layout");
  SimOptions o = ShortRun(traj, out, 5.0, 1.0);
  o.gray = true;
  auto s = RunSim(o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  for (const char* f :
       {"mav0/imu0/data.csv", "mav0/imu0/sensor.yaml", "mav0/cam0/data.csv",
        "mav0/cam0/sensor.yaml", "mav0/state_groundtruth_estimate0/data.csv",
        "mav0/state_groundtruth_estimate0/sensor.yaml", "kalibr_imucam_chain.yaml",
        "kalibr_imu_chain.yaml", "scene/scene.yaml", "cam0_poses_tum.txt", "sim_summary.yaml"})
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f;

  auto ds = ReadAslDataset(out);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  // 5.0 s .. 6.0 s: 401 IMU samples at 400 Hz; frames at 5.0 s + k / 30 whose
  // t_imu = t_cam + 2.524 ms <= 6.0 s: k = 0..29.
  EXPECT_EQ(ds->imu.size(), 401u);
  EXPECT_EQ(ds->groundtruth.size(), 401u);
  EXPECT_EQ(ds->cam0.size(), 30u);
  EXPECT_EQ(s->num_imu, 401);
  EXPECT_EQ(s->num_frames, 30);
  EXPECT_EQ(ds->imu.front().t_ns, s->t_origin_ns + 5'000'000'000);
  EXPECT_EQ(ds->imu[1].t_ns - ds->imu[0].t_ns, 2'500'000);
  EXPECT_EQ(ds->cam0.front().t_ns, s->t_origin_ns + 5'000'000'000);
  EXPECT_EQ(ds->cam0[3].t_ns - ds->cam0[0].t_ns, 100'000'000);
  for (size_t k = 0; k < ds->imu.size(); ++k) EXPECT_EQ(ds->imu[k].t_ns, ds->groundtruth[k].t_ns);

  auto cal = ReadKalibrCamchain(out + "/kalibr_imucam_chain.yaml");
  auto src = ReadKalibrCamchain(cam_path);
  ASSERT_TRUE(cal.ok() && src.ok());
  EXPECT_EQ(cal->camera.width(), 424);
  EXPECT_EQ(cal->camera.height(), 240);
  EXPECT_NEAR(cal->camera.fx(), 0.5 * src->camera.fx(), 1e-9);
  EXPECT_NEAR(cal->camera.cx(), 0.5 * (src->camera.cx() + 0.5) - 0.5, 1e-9);
  EXPECT_EQ(cal->camera.model(), src->camera.model());
  EXPECT_TRUE(cal->T_imu_cam.isApprox(src->T_imu_cam, 1e-12));
  EXPECT_DOUBLE_EQ(cal->time_offset_s, src->time_offset_s);
  for (const ImageRecord& f : ds->cam0) {
    const int64_t t_imu = f.t_ns + SecToNs(cal->time_offset_s);
    EXPECT_GE(t_imu, ds->imu.front().t_ns);
    EXPECT_LE(t_imu, ds->imu.back().t_ns);
  }
  const cv::Mat img = cv::imread(ds->cam0.front().path, cv::IMREAD_UNCHANGED);
  EXPECT_EQ(img.type(), CV_8UC1);
  EXPECT_EQ(img.cols, 424);

  auto imu = ReadKalibrImu(out + "/kalibr_imu_chain.yaml");
  auto imu_src = ReadKalibrImu(imu_path);
  ASSERT_TRUE(imu.ok() && imu_src.ok()) << imu.status().ToString();
  EXPECT_DOUBLE_EQ(imu->gyro_noise_density, imu_src->gyro_noise_density);
  EXPECT_DOUBLE_EQ(imu->accel_random_walk, imu_src->accel_random_walk);
  EXPECT_DOUBLE_EQ(imu->rate_hz, 400.0);

  // The ground truth is the spline: its pose at the first IMU stamp matches
  // the input trajectory there to the fit accuracy.
  auto tum = ReadTumTrajectory(traj);
  ASSERT_TRUE(tum.ok());
  const double t_first = NsToSec(ds->groundtruth.front().t_ns);
  for (const StampedPose& p : *tum) {
    if (std::abs(p.t_s - t_first) < 0.004) {
      const Vec3 d = p.T_world_body.p() - ds->groundtruth.front().T_world_imu.p();
      EXPECT_LT(d.norm(), 0.01);  // 100 Hz input vs a stamp up to 4 ms away
    }
  }
}

TEST(Sim, ErrorsNameTheProblem) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  SimOptions o = ShortRun(traj, "", 0, 1);
  auto r = RunSim(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("sim.out_dir"), std::string::npos);

  o.out_dir = testkit::MakeTempDir("errors");
  o.start_s = 1000.0;  // the trajectory is 81.5 s long
  r = RunSim(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kOutOfRange) << r.status().ToString();

  o.start_s = 0;
  o.renderer = "no_such_renderer";
  r = RunSim(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no_such_renderer"), std::string::npos)
      << r.status().ToString();

  o.renderer = "mesh";
  o.trajectory_path = o.out_dir + "/missing.txt";
  r = RunSim(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("missing.txt"), std::string::npos) << r.status().ToString();

  o.trajectory_path = traj;
  o.width = 0;
  r = RunSim(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("resolution"), std::string::npos);
}

TEST(Sim, RefusesToOverwriteAnEarlierRunUnlessAsked) {
  SimOptions o;
  o.out_dir = testkit::MakeTempDir("overwrite");
  o.scene_only = true;
  ASSERT_TRUE(RunSim(o).ok());
  // A stale file from the earlier run.
  std::ofstream(o.out_dir + "/scene/textures/stale.png") << "x";
  auto again = RunSim(o);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(again.status().message().find("scene"), std::string::npos);
  o.overwrite = true;
  ASSERT_TRUE(RunSim(o).ok());
  EXPECT_FALSE(fs::exists(o.out_dir + "/scene/textures/stale.png"));
  EXPECT_TRUE(fs::exists(o.out_dir + "/scene/scene.yaml"));
}

TEST(Sim, CliWritesTheSceneOnly) {
  const std::string bin = testkit::BinDir() + "/nerfvins-sim";
  ASSERT_TRUE(fs::exists(bin)) << bin;
  const std::string out = testkit::MakeTempDir("cli");
  EXPECT_EQ(std::system((bin + " --help > " + out + "/help.txt").c_str()), 0);
  EXPECT_NE(ReadBytes(out + "/help.txt").find("--scene-only"), std::string::npos);
  EXPECT_EQ(std::system((bin + " --scene-only --scene table_moved --quiet --out " + out +
                         "/ds 2> " + out + "/log.txt")
                            .c_str()),
            0)
      << ReadBytes(out + "/log.txt");
  EXPECT_TRUE(fs::exists(out + "/ds/scene/scene.yaml"));
  EXPECT_FALSE(fs::exists(out + "/ds/mav0"));
  EXPECT_NE(
      std::system((bin + " --out " + out + "/x --scene attic 2> " + out + "/err.txt").c_str()), 0);
  EXPECT_NE(ReadBytes(out + "/err.txt").find("attic"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::sim
