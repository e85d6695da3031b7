// The full pipeline on a simulated segment: nerfvins-sim (RunSim, images
// rendered by the mesh renderer plugin) -> nerfvins-run (RunEstimator, KLT
// front end, --init gt) -> ATE with the evaluator (posyaw alignment), in the
// d455 world (the default benchmark: realism d455, the perturbed Kalibr files
// the sim writes, preset ar_table_d455) and in the clean one (ar_table).
// NV_SIM_SECONDS selects the segment length (6 s in the quick test, 20 s in
// the slow one).
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"
#include "tools/eval/eval.h"
#include "tools/run/run.h"
#include "tools/sim/realism.h"
#include "tools/sim/sim.h"

#ifndef NV_SIM_SECONDS
#define NV_SIM_SECONDS 6.0
#endif

namespace nerfvins::run {
namespace {
namespace fs = std::filesystem;

void RunSegment(const std::string& realism, const std::string& preset) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(cam, "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  NV_REQUIRE_SHARED(imu, "data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  ASSERT_TRUE(fs::exists(testkit::PluginDir() + "/libnerfvins_renderer_mesh.so"))
      << "the mesh renderer plugin is not built in " << testkit::PluginDir();
  const std::string dir = testkit::MakeTempDir("sim_" + realism);
  sim::SimOptions so;
  so.trajectory_path = traj;
  so.out_dir = dir + "/data";
  so.cam_calib_path = cam;
  so.imu_calib_path = imu;
  so.start_s = 10.0;
  so.duration_s = NV_SIM_SECONDS;
  so.seed = 1;
  auto preset_realism = sim::RealismPreset(realism);
  ASSERT_TRUE(preset_realism.ok()) << preset_realism.status().ToString();
  so.realism = *preset_realism;
  if (so.realism.enabled) so.lighting = sim::SceneLighting::kDay;
  so.plugin_dirs = {testkit::PluginDir()};
  so.progress = false;
  auto sim = sim::RunSim(so);
  ASSERT_TRUE(sim.ok()) << sim.status().ToString();

  RunOptions ro;
  ro.dataset_dir = so.out_dir;
  // The calibration is the dataset's own kalibr files: perturbed in d455.
  ro.config_path = testkit::SourceDir() + "/config/estimator/" + preset;
  ro.init = InitMode::kGroundTruth;
  ro.out_path = dir + "/est.txt";
  ro.progress_every = 0;
  std::ostringstream log;
  auto run = RunEstimator(ro, log);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  std::printf("%s", run->BriefReport().c_str());
  EXPECT_EQ(run->num_lost, 0);
  EXPECT_EQ(run->num_resets, 0);
  EXPECT_GT(run->mean_tracked, 100);

  auto est = ReadTumTrajectory(ro.out_path);
  auto gt = ReadTrajectoryAnyFormat(so.out_dir + "/mav0/state_groundtruth_estimate0/data.csv");
  ASSERT_TRUE(est.ok() && gt.ok());
  eval::EvalOptions eo;
  eo.rpe_segments_m = {1.0};
  auto report = eval::EvaluateTrajectories(*est, *gt, eo);
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  std::printf("%s: ATE %.2f cm / %.3f deg over %.1f s (%.1f m), NEES pos %.2f ori %.2f\n",
              realism.c_str(), report->ate_trans_cm.rmse, report->ate_rot_deg.rmse,
              report->duration_s, report->gt_length_m, report->nees.mean_pos,
              report->nees.mean_ori);
  EXPECT_LT(report->ate_trans_cm.rmse, 5.0);
  EXPECT_LT(report->ate_rot_deg.rmse, 1.0);
  EXPECT_LT(report->nees.mean_pos, 20.0);
}

TEST(RunSimTest, D455SegmentHasBoundedError) { RunSegment("d455", "ar_table_d455.yaml"); }

TEST(RunSimTest, CleanSegmentHasBoundedError) { RunSegment("clean", "ar_table.yaml"); }

}  // namespace
}  // namespace nerfvins::run
