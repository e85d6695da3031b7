// Integration tests of the simulator's realism (render through the mesh
// renderer plugin, built in build/lib/nerfvins/plugins): `clean` is the base
// commit's output bit for bit; `d455` / `phone` are deterministic and write a
// truth that matches what the user's files and data hold.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"
#include "tools/sim/sim.h"

namespace nerfvins::sim {
namespace {
namespace fs = std::filesystem;

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

uint64_t Fnv1a(const void* data, size_t n, uint64_t h = 1469598103934665603ull) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

/// The hash of tools/sim/testdata/clean_*.txt: PNG files by their decoded
/// pixels (so a different zlib does not matter), sim_summary.yaml without its
/// three path lines, every other file by its bytes.
uint64_t ContentHash(const fs::path& p, const std::string& rel) {
  if (p.extension() == ".png") {
    const cv::Mat m = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
    const int hdr[3] = {m.rows, m.cols, m.type()};
    uint64_t h = Fnv1a(hdr, sizeof(hdr));
    for (int r = 0; r < m.rows; ++r) h = Fnv1a(m.ptr(r), m.cols * m.elemSize(), h);
    return h;
  }
  std::string s = ReadBytes(p);
  if (rel == "sim_summary.yaml") {
    std::istringstream is(s);
    std::string line, kept;
    while (std::getline(is, line)) {
      if (line.rfind("trajectory:", 0) == 0 || line.rfind("cam_calib:", 0) == 0 ||
          line.rfind("imu_calib:", 0) == 0)
        continue;
      kept += line + "\n";
    }
    s = kept;
  }
  return Fnv1a(s.data(), s.size());
}

std::map<std::string, std::string> HashTree(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), dir).string();
    char buf[20];
    std::snprintf(buf, sizeof(buf), "%016llx",
                  static_cast<unsigned long long>(ContentHash(e.path(), rel)));
    out[rel] = buf;
  }
  return out;
}

std::map<std::string, std::string> ReadHashes(const std::string& path) {
  std::map<std::string, std::string> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    out[line.substr(17)] = line.substr(0, 16);
  }
  return out;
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

SimOptions RealRun(const std::string& traj, const std::string& out, const std::string& preset,
                   double start, double dur) {
  SimOptions o = ShortRun(traj, out, start, dur);
  o.realism = *RealismPreset(preset);
  o.lighting = SceneLighting::kDay;
  return o;
}

/// Rows of a CSV file (lines starting with '#' skipped).
std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    rows.push_back(cells);
  }
  return rows;
}

#define REQUIRE_MESH_PLUGIN()                                                     \
  ASSERT_TRUE(fs::exists(testkit::PluginDir() + "/libnerfvins_renderer_mesh.so")) \
      << "the mesh renderer plugin is not built in " << testkit::PluginDir()      \
      << " (build target nerfvins_renderer_mesh)"

TEST(SimRealism, CleanIsTheBaseCommitsOutputBitForBit) {
  NV_REQUIRE_SHARED(traj1, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(traj2, "data/trajectories/ar_table_02.txt");
  NV_REQUIRE_SHARED(calib_dir, "data/calib/ar_table_d455");
  REQUIRE_MESH_PLUGIN();
  const std::string testdata = testkit::SourceDir() + "/tools/sim/testdata/";
  struct Case {
    std::string expected;
    SimOptions options;
  };
  std::vector<Case> cases;
  cases.push_back({testdata + "clean_ar_table_01_start10_dur1.txt",
                   ShortRun(traj1, testkit::MakeTempDir("clean1"), 10.0, 1.0)});
  SimOptions gray = ShortRun(traj2, testkit::MakeTempDir("clean2"), 20.0, 0.5);
  gray.gray = true;
  gray.image_noise_sigma = 2.0;
  gray.seed = 7;
  gray.initial_bias_gyro = Vec3(0.01, 0.0, -0.02);
  gray.scene = SceneVariant::kWhiteboard;
  cases.push_back({testdata + "clean_ar_table_02_gray_noise.txt", gray});
  for (const Case& c : cases) {
    ASSERT_FALSE(c.options.realism.enabled);  // the default realism is clean
    ASSERT_EQ(c.options.lighting, SceneLighting::kFlat);
    auto s = RunSim(c.options);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const auto expected = ReadHashes(c.expected);
    ASSERT_GT(expected.size(), 100u) << c.expected;
    const auto got = HashTree(c.options.out_dir);
    EXPECT_EQ(got.size(), expected.size()) << c.expected;
    int differ = 0;
    for (const auto& [file, hash] : expected) {
      auto it = got.find(file);
      if (it == got.end()) {
        ADD_FAILURE() << file << " missing (" << c.expected << ")";
      } else if (it->second != hash && ++differ <= 10) {
        ADD_FAILURE() << file << " differs from the base commit's (" << c.expected << ")";
      }
    }
    EXPECT_EQ(differ, 0);
  }
}

TEST(SimRealism, SameSeedSameBytesWhateverTheThreads) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(calib_dir, "data/calib/ar_table_d455");
  REQUIRE_MESH_PLUGIN();
  SimOptions a = RealRun(traj, testkit::MakeTempDir("real_a"), "d455", 30.0, 0.5);
  a.num_threads = 2;
  SimOptions b = a;
  b.out_dir = testkit::MakeTempDir("real_b");
  b.num_threads = 1;
  SimOptions c = a;
  c.out_dir = testkit::MakeTempDir("real_c");
  c.seed = 2;
  for (const SimOptions* o : {&a, &b, &c}) {
    auto s = RunSim(*o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
  }
  const std::set<std::string> files = FilesUnder(a.out_dir);
  EXPECT_EQ(files, FilesUnder(b.out_dir));
  int images = 0;
  for (const std::string& f : files) {
    EXPECT_TRUE(ReadBytes(fs::path(a.out_dir) / f) == ReadBytes(fs::path(b.out_dir) / f))
        << f << " differs between 2 threads and 1";
    images += f.rfind("mav0/cam0/data/", 0) == 0;
  }
  EXPECT_EQ(images, 15);
  // Another seed: other draws, other noise, other stamps; same scene.
  for (const char* f : {"truth/realism.yaml", "mav0/imu0/data.csv", "mav0/cam0/data.csv",
                        "kalibr_imucam_chain.yaml"})
    EXPECT_FALSE(ReadBytes(fs::path(a.out_dir) / f) == ReadBytes(fs::path(c.out_dir) / f)) << f;
  EXPECT_TRUE(ReadBytes(fs::path(a.out_dir) / "scene/scene.yaml") ==
              ReadBytes(fs::path(c.out_dir) / "scene/scene.yaml"));
  EXPECT_TRUE(ReadBytes(fs::path(a.out_dir) / "truth/kalibr_imucam_chain.yaml") ==
              ReadBytes(fs::path(c.out_dir) / "truth/kalibr_imucam_chain.yaml"));
}

TEST(SimRealism, TruthMatchesWhatTheUsersFilesAndDataHold) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(imu_path, "data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  REQUIRE_MESH_PLUGIN();
  SimOptions o = RealRun(traj, testkit::MakeTempDir("truth"), "d455", 40.0, 1.0);
  o.seed = 11;
  o.initial_bias_accel = Vec3(0.0, 0.01, 0.0);  // added to the drawn turn-on bias
  auto s = RunSim(o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  const std::string out = o.out_dir;
  for (const char* f : {"truth/kalibr_imucam_chain.yaml", "truth/kalibr_imu_chain.yaml",
                        "truth/realism.yaml", "truth/frames.csv", "kalibr_imucam_chain.yaml",
                        "kalibr_imu_chain.yaml", "cam0_poses_tum.txt"})
    EXPECT_TRUE(fs::exists(fs::path(out) / f)) << f;
  const RealismDraw draw = DrawRealism(o.realism, o.seed);

  // Calibration: the user's is the truth perturbed by the draw; the truth is
  // the shared calibration scaled to 424 x 240.
  auto truth = ReadKalibrCamchain(out + "/truth/kalibr_imucam_chain.yaml");
  auto user = ReadKalibrCamchain(out + "/kalibr_imucam_chain.yaml");
  auto inputs = LoadSimInputs(o);
  ASSERT_TRUE(truth.ok() && user.ok() && inputs.ok());
  EXPECT_MATRIX_NEAR(truth->camera.params(), inputs->calib.camera.params(), 1e-12);
  EXPECT_TRUE(truth->T_imu_cam.isApprox(inputs->calib.T_imu_cam, 1e-12));
  EXPECT_NEAR(truth->time_offset_s, inputs->calib.time_offset_s, 1e-15);
  const CameraCalibration expected_user = PerturbCalibration(*truth, draw);
  EXPECT_MATRIX_NEAR(user->camera.params(), expected_user.camera.params(), 1e-9);
  EXPECT_TRUE(user->T_imu_cam.isApprox(expected_user.T_imu_cam, 1e-9));
  EXPECT_NEAR(user->time_offset_s, expected_user.time_offset_s, 1e-12);
  EXPECT_GT((user->camera.params() - truth->camera.params()).norm(), 0.0);
  auto cam_yaml = ReadBytes(out + "/mav0/cam0/sensor.yaml");
  EXPECT_NE(cam_yaml.find("timeshift_cam_imu"), std::string::npos);

  // IMU noise: the user's file keeps the Kalibr figures, the truth is 1.3x.
  auto user_noise = ReadKalibrImu(out + "/kalibr_imu_chain.yaml");
  auto true_noise = ReadKalibrImu(out + "/truth/kalibr_imu_chain.yaml");
  auto kalibr = ReadKalibrImu(imu_path);
  ASSERT_TRUE(user_noise.ok() && true_noise.ok() && kalibr.ok());
  EXPECT_DOUBLE_EQ(user_noise->gyro_noise_density, kalibr->gyro_noise_density);
  EXPECT_DOUBLE_EQ(user_noise->accel_random_walk, kalibr->accel_random_walk);
  EXPECT_NEAR(true_noise->gyro_noise_density, 1.3 * kalibr->gyro_noise_density, 1e-15);
  EXPECT_NEAR(true_noise->accel_noise_density, 1.3 * kalibr->accel_noise_density, 1e-15);
  EXPECT_NEAR(true_noise->gyro_random_walk, 1.3 * kalibr->gyro_random_walk, 1e-15);
  EXPECT_NEAR(true_noise->accel_random_walk, 1.3 * kalibr->accel_random_walk, 1e-15);

  // IMU data: quantized to the LSB, stamps jittered around the ground truth's;
  // the ground truth's bias columns hold the true (turn-on + walk) biases.
  auto ds = ReadAslDataset(out);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_EQ(ds->imu.size(), ds->groundtruth.size());
  double jitter2 = 0.0;
  for (size_t k = 0; k < ds->imu.size(); ++k) {
    for (int a = 0; a < 3; ++a) {
      const double g = ds->imu[k].gyro[a] / o.realism.imu.gyro_lsb;
      const double f = ds->imu[k].accel[a] / o.realism.imu.accel_lsb;
      ASSERT_NEAR(g, std::round(g), 1e-6) << k;
      ASSERT_NEAR(f, std::round(f), 1e-6) << k;
    }
    jitter2 += std::pow((ds->imu[k].t_ns - ds->groundtruth[k].t_ns) * 1e-9, 2);
    if (k > 0) {
      ASSERT_GT(ds->imu[k].t_ns, ds->imu[k - 1].t_ns);
    }
  }
  const double jitter = std::sqrt(jitter2 / ds->imu.size());
  EXPECT_GT(jitter, 0.75 * 20e-6);
  EXPECT_LT(jitter, 1.25 * 20e-6);
  EXPECT_MATRIX_NEAR(ds->groundtruth.front().bias_gyro, draw.gyro_bias, 1e-9);
  EXPECT_MATRIX_NEAR(ds->groundtruth.front().bias_accel, draw.accel_bias + Vec3(0.0, 0.01, 0.0),
                     1e-9);
  // The ground truth is the true trajectory: the spline at the true stamps.
  for (size_t k = 0; k < ds->groundtruth.size(); k += 97) {
    auto T = inputs->spline.Pose(NsToSec(ds->groundtruth[k].t_ns - inputs->t_origin_ns));
    ASSERT_TRUE(T.ok());
    EXPECT_LT((T->p() - ds->groundtruth[k].T_world_imu.p()).norm(), 1e-6);
  }
  const std::string realism_yaml = ReadBytes(out + "/truth/realism.yaml");
  EXPECT_NE(realism_yaml.find("seed: 11"), std::string::npos);
  EXPECT_NE(realism_yaml.find("gyro_turn_on_bias"), std::string::npos);

  // frames.csv: one row per frame, in data.csv order; exposure within the AE
  // limits; the centre row mid-exposure at the stamp + the true time offset.
  const auto rows = ReadCsv(out + "/truth/frames.csv");
  ASSERT_EQ(rows.size(), ds->cam0.size());
  ASSERT_EQ(rows.size(), 30u);
  for (size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), 12u);
    EXPECT_EQ(std::stoll(rows[i][0]), ds->cam0[i].t_ns);
    const int64_t row0 = std::stoll(rows[i][1]), start = std::stoll(rows[i][2]),
                  end = std::stoll(rows[i][3]);
    const double T = std::stod(rows[i][4]), gain = std::stod(rows[i][5]);
    EXPECT_GE(T, 1e-3 - 1e-12);
    EXPECT_LE(T, 20e-3 + 1e-12);
    EXPECT_GE(gain, 1.0);
    EXPECT_LE(gain, 8.0);
    EXPECT_NEAR(static_cast<double>(end - start), T * 1e9, 1.5);
    EXPECT_NEAR(static_cast<double>(row0 - start), 0.5 * T * 1e9, 1.0);
    EXPECT_EQ(std::stoll(rows[i][6]), 0);  // global shutter
    const double offset_s = NsToSec(row0 - ds->cam0[i].t_ns);
    EXPECT_NEAR(offset_s, truth->time_offset_s, 5 * 100e-6) << i;  // camera jitter 100 us
    EXPECT_GE(std::stoi(rows[i][9]), 1);
  }
  // Frames are 8-bit RGB at the output size.
  const cv::Mat img = cv::imread(ds->cam0.front().path, cv::IMREAD_UNCHANGED);
  EXPECT_EQ(img.type(), CV_8UC3);
  EXPECT_EQ(img.cols, 424);
}

TEST(SimRealism, PhoneRollingShutterRowTimesInTheTruth) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  REQUIRE_MESH_PLUGIN();
  SimOptions o = RealRun(traj, testkit::MakeTempDir("phone"), "phone", 50.0, 0.2);
  auto s = RunSim(o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  const auto rows = ReadCsv(o.out_dir + "/truth/frames.csv");
  ASSERT_EQ(rows.size(), 6u);
  for (const auto& r : rows) {
    EXPECT_EQ(std::stoll(r[6]), 25'000'000);                     // readout
    EXPECT_NEAR(std::stod(r[7]), 25e6 / 239.0, 1e-6);            // line delay
    EXPECT_EQ(std::stoll(r[8]) - std::stoll(r[1]), 25'000'000);  // last row - row 0
    EXPECT_GE(std::stoi(r[9]), 16);                              // >= 16 bands of render times
  }
  EXPECT_GE(s->num_renders, 6 * 16);
}

TEST(SimRealism, LightingPresetsChangeTheSceneNotTheGeometry) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  REQUIRE_MESH_PLUGIN();
  const std::string dir = testkit::MakeTempDir("lighting");
  Scene scene = BuildArTableScene(SceneVariant::kDefault);
  PluginHostOptions host;
  host.search_dirs = {testkit::PluginDir()};
  SimOptions o = ShortRun(traj, dir, 0, 0);
  auto inputs = LoadSimInputs(o);
  ASSERT_TRUE(inputs.ok());
  auto T_world_imu = inputs->spline.Pose(30.0);
  ASSERT_TRUE(T_world_imu.ok());
  const SE3d T_world_cam = *T_world_imu * inputs->calib.T_imu_cam;
  std::map<std::string, double> mean;
  std::map<std::string, cv::Mat> depth;
  for (const SceneLighting l :
       {SceneLighting::kFlat, SceneLighting::kDay, SceneLighting::kEvening, SceneLighting::kLamp}) {
    const std::string name = SceneLightingName(l);
    ApplySceneLighting(l, &scene);
    ASSERT_TRUE(WriteScene(scene, dir + "/" + name).ok());
    const std::string yaml = ReadBytes(dir + "/" + name + "/scene.yaml");
    EXPECT_EQ(yaml.find("model: lights") != std::string::npos, l != SceneLighting::kFlat) << name;
    auto r =
        CreateRendererPlugin("mesh", "scene_dir: \"" + dir + "/" + name + "\"\nthreads: 2\n", host);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    auto view = (*r)->Render(T_world_cam, inputs->calib.camera);
    ASSERT_TRUE(view.ok()) << view.status().ToString();
    mean[name] = cv::mean(view->rgb)[0] + cv::mean(view->rgb)[1] + cv::mean(view->rgb)[2];
    depth[name] = view->depth;
  }
  // Evening is dimmer than day, the lamp leaves most of the room dark.
  EXPECT_LT(mean["evening"], 0.8 * mean["day"]);
  EXPECT_LT(mean["lamp"], 0.8 * mean["day"]);
  // Lighting moves no geometry.
  for (const char* n : {"day", "evening", "lamp"})
    EXPECT_EQ(cv::norm(depth[n], depth["flat"], cv::NORM_INF), 0.0) << n;
  // Flat is the clean scene file, unchanged.
  ASSERT_TRUE(WriteArTableScene(dir + "/clean", SceneVariant::kDefault).ok());
  EXPECT_EQ(ReadBytes(dir + "/clean/scene.yaml"), ReadBytes(dir + "/flat/scene.yaml"));
}

TEST(SimRealism, CliOptionsAndErrors) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  const std::string bin = testkit::BinDir() + "/nerfvins-sim";
  ASSERT_TRUE(fs::exists(bin)) << bin;
  const std::string out = testkit::MakeTempDir("realism_cli");
  EXPECT_EQ(std::system((bin + " --help > " + out + "/help.txt").c_str()), 0);
  const std::string help = ReadBytes(out + "/help.txt");
  for (const char* flag : {"--realism", "--realism-config", "--lighting", "--compare-frame"})
    EXPECT_NE(help.find(flag), std::string::npos) << flag;
  std::ofstream(out + "/bad.yaml") << "camera:\n  sensor: {ful_well_e: 100}\n";
  auto run = [&](const std::string& args) {
    return std::system((bin + " --trajectory " + traj + " --quiet --out " + out + "/ds " + args +
                        " 2> " + out + "/err.txt")
                           .c_str());
  };
  EXPECT_NE(run("--realism d455 --realism-config " + out + "/bad.yaml"), 0);
  EXPECT_NE(ReadBytes(out + "/err.txt").find("camera.sensor.ful_well_e"), std::string::npos)
      << ReadBytes(out + "/err.txt");
  EXPECT_NE(run("--realism-config " + out + "/bad.yaml"), 0);  // clean has nothing to configure
  EXPECT_NE(ReadBytes(out + "/err.txt").find("needs --realism d455 or phone"), std::string::npos);
  EXPECT_NE(run("--realism dslr"), 0);
  EXPECT_NE(ReadBytes(out + "/err.txt").find("dslr"), std::string::npos);
  EXPECT_NE(run("--lighting moonlight"), 0);
  EXPECT_NE(ReadBytes(out + "/err.txt").find("moonlight"), std::string::npos);
  EXPECT_NE(run("--realism d455 --image-noise 2"), 0);
  EXPECT_NE(ReadBytes(out + "/err.txt").find("image_noise_sigma"), std::string::npos);
  EXPECT_FALSE(fs::exists(out + "/ds/mav0"));
}

}  // namespace
}  // namespace nerfvins::sim
