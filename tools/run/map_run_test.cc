// The NeRF-VINS map update end to end on a simulated segment (issue 4 tests):
// nerfvins-sim (ar_table_02, 8 s) -> a renderer_mesh map of the same world
// (nerfvins-map build) -> RunEstimator with --map, against VIO only on the
// same data. The map frame is the simulator's world, so the evaluation uses
// no alignment: the map must hold the absolute pose, not just the shape.
//
// Checked: the map bounds the error (and beats VIO) with the IMU biases
// wrong at start; a 20 cm initial position error is corrected; a renderer
// that fails, or is too slow, leaves the VIO running (failing: the exact VIO
// trajectory; slow: jobs dropped, every image still gets its pose); the
// descriptor plugin is swapped by the preset alone.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"
#include "tools/eval/eval.h"
#include "tools/map/run_map.h"
#include "tools/run/run.h"
#include "tools/sim/sim.h"

namespace nerfvins::run {
namespace {
namespace fs = std::filesystem;

constexpr double kSegmentStart = 10.0;
constexpr double kSegmentSeconds = 8.0;

struct World {
  std::string dir;
  std::string data;         ///< ar_table_02 segment, zero initial biases
  std::string data_biased;  ///< the same with non-zero initial biases
  std::string map;          ///< renderer_mesh map of the default scene
  std::string skip;         ///< why the suite cannot run ("" = it can)
};

const World& TheWorld() {
  static const World w = [] {
    World w;
    const std::string shared = testkit::SharedDir();
    const std::string traj = shared + "/data/trajectories/ar_table_02.txt";
    const std::string cam = shared + "/data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml";
    const std::string imu = shared + "/data/calib/ar_table_d455/kalibr_imu_chain.yaml";
    for (const std::string& f : {traj, cam, imu}) {
      if (!fs::exists(f)) {
        w.skip = "SKIPPED: shared data missing: " + f + " (set NERFVINS_SHARED_DIR)";
        return w;
      }
    }
    if (!fs::exists(testkit::PluginDir() + "/libnerfvins_renderer_mesh.so")) {
      w.skip = "the mesh renderer plugin is not built in " + testkit::PluginDir();
      return w;
    }
    w.dir = testkit::MakeTempDir("maprun");
    auto simulate = [&](const std::string& out, bool biased) -> Status {
      sim::SimOptions so;
      so.trajectory_path = traj;
      so.out_dir = out;
      so.cam_calib_path = cam;
      so.imu_calib_path = imu;
      so.start_s = kSegmentStart;
      so.duration_s = kSegmentSeconds;
      so.seed = 1;
      so.plugin_dirs = {testkit::PluginDir()};
      so.progress = false;
      if (biased) {
        so.initial_bias_gyro = Vec3(0.01, -0.01, 0.01);  // rad/s: 0.6 deg/s per axis
        so.initial_bias_accel = Vec3(0.1, -0.1, 0.1);    // m/s^2
      }
      Result<sim::SimSummary> r = sim::RunSim(so);
      return r.ok() ? Status::Ok() : r.status();
    };
    w.data = w.dir + "/seg";
    w.data_biased = w.dir + "/seg_biased";
    for (auto [out, biased] :
         {std::make_pair(w.data, false), std::make_pair(w.data_biased, true)}) {
      const Status s = simulate(out, biased);
      if (!s.ok()) {
        w.skip = "simulation failed: " + s.ToString();
        return w;
      }
    }
    map::MapBuildOptions mo;
    mo.dataset_dir = w.data;
    mo.renderer = "mesh";
    mo.out_dir = w.dir + "/map_mesh";
    mo.target_count = 40;
    mo.plugin_dirs = {testkit::PluginDir()};
    mo.progress = false;
    std::ostringstream out, log;
    Result<map::MapBuildSummary> m = map::RunMapBuild(mo, out, log);
    if (!m.ok()) {
      w.skip = "map build failed: " + m.status().ToString();
      return w;
    }
    w.map = mo.out_dir;
    return w;
  }();
  return w;
}

RunOptions Options(const std::string& data, const std::string& out) {
  RunOptions ro;
  ro.dataset_dir = data;
  ro.config_path = testkit::SourceDir() + "/config/estimator/ar_table_map.yaml";
  ro.init = InitMode::kGroundTruth;
  ro.out_path = out;
  ro.progress_every = 0;
  ro.plugin_dirs = {testkit::PluginDir()};
  return ro;
}

struct Outcome {
  RunSummary summary;
  eval::EvalReport report;
};

Outcome RunAndEvaluate(const RunOptions& ro) {
  std::ostringstream log;
  Result<RunSummary> run = RunEstimator(ro, log);
  EXPECT_TRUE(run.ok()) << run.status().ToString() << "\n" << log.str();
  if (!run.ok()) return {};
  auto est = ReadTumTrajectory(ro.out_path);
  auto gt = ReadTrajectoryAnyFormat(ro.dataset_dir + "/mav0/state_groundtruth_estimate0/data.csv");
  EXPECT_TRUE(est.ok() && gt.ok());
  eval::EvalOptions eo;
  eo.align = eval::AlignMode::kNone;  // the map frame is the simulator's world
  eo.rpe_segments_m = {1.0};
  auto report = eval::EvaluateTrajectories(*est, *gt, eo);
  EXPECT_TRUE(report.ok()) << report.status().ToString();
  if (!report.ok()) return {};
  std::printf(
      "%s: ATE %.2f cm / %.3f deg (max %.2f cm), map applied %lld/%lld, inliers/update %.1f\n",
      fs::path(ro.out_path).stem().c_str(), report->ate_trans_cm.rmse, report->ate_rot_deg.rmse,
      report->ate_trans_cm.max, static_cast<long long>(run->map_applied),
      static_cast<long long>(run->map_submitted), run->mean_inliers_per_update);
  return {*run, *report};
}

#define NV_REQUIRE_WORLD()                                     \
  const World& w = TheWorld();                                 \
  if (w.skip.rfind("SKIPPED", 0) == 0) GTEST_SKIP() << w.skip; \
  ASSERT_TRUE(w.skip.empty()) << w.skip

TEST(MapRunTest, MapBoundsTheErrorWhenTheBiasesAreWrongAtStart) {
  NV_REQUIRE_WORLD();
  // The filter starts from zero biases; the data has 0.01 rad/s and 0.1 m/s^2.
  RunOptions vio = Options(w.data_biased, w.dir + "/bias_vio.txt");
  vio.init_zero_bias = true;
  RunOptions with_map = vio;
  with_map.out_path = w.dir + "/bias_map.txt";
  with_map.map_dir = w.map;
  with_map.map_synchronous = 1;
  const Outcome v = RunAndEvaluate(vio);
  const Outcome m = RunAndEvaluate(with_map);
  ASSERT_TRUE(m.summary.map_enabled);
  EXPECT_EQ(m.summary.num_poses, v.summary.num_poses);
  EXPECT_EQ(m.summary.map_failed, 0);
  EXPECT_GT(m.summary.map_applied, 0.9 * m.summary.map_submitted);
  EXPECT_GT(m.summary.mean_inliers_per_update, 50);
  // Issue 4's accuracy bar for the mesh oracle (1 cm, 0.3 deg), here with
  // wrong biases, and a third of the VIO's error.
  EXPECT_LT(m.report.ate_trans_cm.rmse, 1.0);
  EXPECT_LT(m.report.ate_rot_deg.rmse, 0.3);
  EXPECT_LT(m.report.ate_trans_cm.rmse, v.report.ate_trans_cm.rmse / 3.0);
  EXPECT_LT(m.report.ate_trans_cm.max, 3.0) << "bounded over the whole segment";
}

TEST(MapRunTest, RecoversFromA20cmInitialPositionError) {
  NV_REQUIRE_WORLD();
  RunOptions vio = Options(w.data, w.dir + "/off_vio.txt");
  vio.init_position_offset_m = Vec3(0.20, 0.0, 0.0);
  vio.init_position_sigma_m = 0.30;
  RunOptions with_map = vio;
  with_map.out_path = w.dir + "/off_map.txt";
  with_map.map_dir = w.map;
  with_map.map_synchronous = 1;
  const Outcome v = RunAndEvaluate(vio);
  const Outcome m = RunAndEvaluate(with_map);
  ASSERT_FALSE(m.report.trans_err_cm.empty());
  // VIO cannot see an absolute offset: it keeps most of it.
  EXPECT_GT(v.report.ate_trans_cm.median, 15.0);
  EXPECT_GT(m.report.trans_err_cm.front(), 15.0) << "the run starts 20 cm off";
  // With the map: under 2 cm from 2 s on.
  const double t0 = m.report.t_s.front();
  double worst_after_2s = 0;
  for (size_t i = 0; i < m.report.t_s.size(); ++i) {
    if (m.report.t_s[i] - t0 >= 2.0)
      worst_after_2s = std::max(worst_after_2s, m.report.trans_err_cm[i]);
  }
  EXPECT_LT(worst_after_2s, 2.0);
}

TEST(MapRunTest, FailingRendererIsSkippedAndTheVioGoesOn) {
  NV_REQUIRE_WORLD();
  const fs::path cfg = fs::path(w.dir) / "flaky_fail.yaml";
  std::ofstream(cfg) << "fail_every: 1\n";
  RunOptions vio = Options(w.data, w.dir + "/fail_vio.txt");
  RunOptions with_map = vio;
  with_map.out_path = w.dir + "/fail_map.txt";
  with_map.map_dir = w.map;
  with_map.renderer = "flaky";
  with_map.renderer_config_path = cfg.string();
  with_map.map_synchronous = 1;
  const Outcome v = RunAndEvaluate(vio);
  const Outcome m = RunAndEvaluate(with_map);
  EXPECT_EQ(m.summary.renderer_name, "flaky");
  EXPECT_EQ(m.summary.num_poses, v.summary.num_poses);
  EXPECT_GT(m.summary.map_submitted, 0);
  EXPECT_EQ(m.summary.map_failed, m.summary.map_submitted);
  EXPECT_EQ(m.summary.map_applied, 0);
  // Nothing reached the filter: the trajectory is the VIO's, to the byte.
  std::ifstream a(vio.out_path), b(with_map.out_path);
  std::stringstream sa, sb;
  sa << a.rdbuf();
  sb << b.rdbuf();
  EXPECT_EQ(sa.str(), sb.str());
}

TEST(MapRunTest, SlowRendererDropsJobsAndEveryImageGetsItsPose) {
  NV_REQUIRE_WORLD();
  const fs::path cfg = fs::path(w.dir) / "flaky_slow.yaml";
  std::ofstream(cfg) << "delay_ms: 400\n";
  RunOptions with_map = Options(w.data, w.dir + "/slow_map.txt");
  with_map.map_dir = w.map;
  with_map.renderer = "flaky";
  with_map.renderer_config_path = cfg.string();
  with_map.map_synchronous = 0;  // the worker thread, latest wins
  const Outcome m = RunAndEvaluate(with_map);
  const int images = static_cast<int>(kSegmentSeconds * 30) - 1;
  EXPECT_GE(m.summary.num_poses, images);
  // Every job takes > 400 ms: at most one per 400 ms of the run completes,
  // the others are replaced by newer frames (latest wins) and counted.
  EXPECT_GT(m.summary.map_dropped, 0);
  EXPECT_LE(m.summary.map_completed, m.summary.seconds_total / 0.4 + 1);
  EXPECT_GE(m.summary.map_completed + m.summary.map_dropped, m.summary.map_submitted - 1)
      << "every submitted job is completed, dropped, or (one) still running at the end";
  EXPECT_EQ(m.summary.map_failed, 0);
  // The flaky renderer's grey image has no features: skipped, never applied.
  EXPECT_EQ(m.summary.map_applied, 0);
  EXPECT_EQ(m.summary.map_completed, m.summary.map_skipped);
  EXPECT_LT(m.report.ate_trans_cm.rmse, 5.0) << "the VIO kept going";
}

TEST(MapRunTest, DescriptorPluginIsSwappedByThePresetAlone) {
  NV_REQUIRE_WORLD();
  const std::string base = testkit::SourceDir() + "/config/estimator/ar_table_map.yaml";
  for (const std::string name : {"orb", "akaze"}) {
    const fs::path cfg = fs::path(w.dir) / ("preset_" + name + ".yaml");
    std::ofstream(cfg) << "base: " << base << "\nmap:\n  descriptor: " << name
                       << "\n  synchronous: true\n";
    RunOptions ro = Options(w.data, w.dir + "/swap_" + name + ".txt");
    ro.config_path = cfg.string();
    ro.map_dir = w.map;
    ro.duration_s = 3.0;
    const Outcome m = RunAndEvaluate(ro);
    EXPECT_EQ(m.summary.descriptor_name, name);
    EXPECT_EQ(m.summary.renderer_name, "mesh");
    EXPECT_GT(m.summary.map_applied, 0) << name;
    EXPECT_GT(m.summary.mean_inliers_per_update, 20) << name;
  }
}

}  // namespace
}  // namespace nerfvins::run
