// End to end: simulate a 20 s AR-table sequence (RunSim, tools/sim), stream it
// with the real `nerfvins-client stream` through the real `nerfvins-server`
// (config/server_lossless.yaml: every frame processed, none dropped), and
// check that the trajectory file is byte-for-byte the one `nerfvins-run`
// (tools/run RunEstimator) writes for the same data and options (--init gt,
// default estimator options).
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <sstream>

#include "server/sensor/io.h"
#include "tests/integration/service/process_util.h"
#include "tests/testkit/testkit.h"
#include "tools/run/run.h"
#include "tools/sim/sim.h"

namespace nerfvins::service::testing {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

TEST(StreamE2E, LosslessStreamReproducesNerfvinsRun) {
  NV_REQUIRE_SHARED(traj, "data/trajectories/ar_table_01.txt");
  NV_REQUIRE_SHARED(cam_calib, "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  NV_REQUIRE_SHARED(imu_calib, "data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  ASSERT_TRUE(fs::exists(nerfvins::testkit::PluginDir() + "/libnerfvins_renderer_mesh.so"))
      << "the mesh renderer plugin is not built (target nerfvins_renderer_mesh)";
  const std::string dir = nerfvins::testkit::MakeTempDir("stream_e2e");
  const auto t0 = std::chrono::steady_clock::now();
  auto seconds = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };

  // 1. A 20 s sequence (600 frames at 30 Hz, 400 Hz IMU), colour PNGs.
  sim::SimOptions so;
  so.trajectory_path = traj;
  so.out_dir = dir + "/seq";
  so.cam_calib_path = cam_calib;
  so.imu_calib_path = imu_calib;
  so.start_s = 5.0;
  so.duration_s = 20.0;
  so.plugin_dirs = {nerfvins::testkit::PluginDir()};
  so.progress = false;
  Result<sim::SimSummary> sim = sim::RunSim(so);
  ASSERT_TRUE(sim.ok()) << sim.status().ToString();
  ASSERT_GE(sim->num_frames, 590);
  std::cout << "[ INFO     ] simulated " << sim->num_frames << " frames in " << seconds() << " s\n";

  // 2. nerfvins-run on it.
  run::RunOptions ro;
  ro.dataset_dir = so.out_dir;
  ro.init = run::InitMode::kGroundTruth;
  ro.out_path = dir + "/est_run.txt";
  ro.progress_every = 0;
  std::ostringstream run_log;
  Result<run::RunSummary> rs = run::RunEstimator(ro, run_log);
  ASSERT_TRUE(rs.ok()) << rs.status().ToString() << "\n" << run_log.str();
  ASSERT_GE(rs->num_poses, 590);
  std::cout << "[ INFO     ] nerfvins-run: " << rs->num_poses << " poses, at " << seconds()
            << " s\n";

  // 3. The real server, lossless.
  const std::string cfg = nerfvins::testkit::SourceDir() + "/config/server_lossless.yaml";
  const std::string port_file = dir + "/port.txt";
  Subprocess server(nerfvins::testkit::BinDir() + "/nerfvins-server",
                    {"--config", cfg, "--listen", "127.0.0.1:0", "--port-file", port_file},
                    dir + "/server.log");
  ASSERT_TRUE(WaitFor([&] { return fs::exists(port_file); }, milliseconds(20000))) << server.Log();
  const std::string address = "127.0.0.1:" + std::to_string(std::stoi(ReadFileText(port_file)));

  // 4. The real client, as fast as the server accepts.
  const std::string est_stream = dir + "/est_stream.txt";
  std::string client_out;
  const int code = RunCommand(nerfvins::testkit::BinDir() + "/nerfvins-client",
                              {"stream", "--server", address, "--dataset", so.out_dir, "--init",
                               "gt", "--fast", "--encoding", "png", "--out", est_stream, "--quiet"},
                              &client_out, milliseconds(240000));
  ASSERT_EQ(code, 0) << client_out << "\n--- server log ---\n" << server.Log();
  EXPECT_NE(client_out.find(" 0 dropped"), std::string::npos) << client_out;
  std::cout << "[ INFO     ] streamed at " << seconds() << " s: " << client_out;

  // 5. The same trajectory, to the byte.
  Result<std::vector<StampedPose>> a = ReadTumTrajectory(ro.out_path);
  Result<std::vector<StampedPose>> b = ReadTumTrajectory(est_stream);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(a->size(), b->size());
  double max_dp = 0.0, max_dq = 0.0;
  for (size_t i = 0; i < a->size(); ++i) {
    EXPECT_EQ((*a)[i].t_s, (*b)[i].t_s) << i;
    max_dp = std::max(max_dp, ((*a)[i].T_world_body.p() - (*b)[i].T_world_body.p()).norm());
    max_dq = std::max(max_dq, (*a)[i].T_world_body.q().angularDistance((*b)[i].T_world_body.q()));
  }
  EXPECT_EQ(max_dp, 0.0);
  EXPECT_EQ(max_dq, 0.0);
  EXPECT_EQ(ReadFileText(est_stream), ReadFileText(ro.out_path)) << "the TUM files differ";

  server.Signal(SIGTERM);
  EXPECT_EQ(server.Wait(milliseconds(10000)), 0) << server.Log();
}

}  // namespace
}  // namespace nerfvins::service::testing
