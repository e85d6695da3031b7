// nerfvins-run on the real EuRoC excerpt (../shared): static and
// ground-truth initialization, determinism, outputs and errors.
#include "tools/run/run.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::run {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class RunTest : public ::testing::Test {
 protected:
  RunOptions Base(const std::string& dataset, const std::string& out) {
    RunOptions o;
    o.dataset_dir = dataset;
    o.calib_path = testkit::SharedPath("data/calib/euroc/kalibr_imucam_chain.yaml");
    o.imu_calib_path = testkit::SharedPath("data/calib/euroc/kalibr_imu_chain.yaml");
    o.config_path = testkit::SourceDir() + "/config/estimator/euroc.yaml";
    o.out_path = out;
    o.progress_every = 0;
    return o;
  }
};

TEST_F(RunTest, StaticInitializationWritesTumWithCovarianceDeterministically) {
  NV_REQUIRE_SHARED(dataset, "data/euroc_v1_01_start");
  const std::string dir = testkit::MakeTempDir("run");
  RunOptions o = Base(dataset, dir + "/a.txt");
  o.timing_json_path = dir + "/t.json";
  std::ostringstream log;
  auto s = RunEstimator(o, log);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->num_images, 95);
  EXPECT_GT(s->num_poses, 70);
  EXPECT_LE(s->t_init_s, 2.0);
  EXPECT_GT(s->num_zupt, 50);
  auto poses = ReadTumTrajectory(o.out_path);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(static_cast<int>(poses->size()), s->num_poses);
  ASSERT_TRUE(poses->front().cov_rotation.has_value());
  ASSERT_TRUE(poses->front().cov_position.has_value());
  EXPECT_GT(poses->front().cov_position->trace(), 0.0);
  // Stamps in the IMU clock (the EuRoC time shift is 0 here).
  auto ds = ReadAslDataset(dataset);
  ASSERT_TRUE(ds.ok());
  EXPECT_NEAR(poses->back().t_s, ds->cam0.back().t_ns * 1e-9, 1e-6);
  // Timing JSON.
  const nlohmann::json j = nlohmann::json::parse(ReadAll(o.timing_json_path));
  EXPECT_EQ(j["num_images"].get<int>(), 95);
  for (const char* clock : {"wall", "cpu"}) {
    for (const char* k : {"tracking", "propagation", "msckf", "slam", "update", "total"}) {
      ASSERT_TRUE(j["stages_ms"][clock].contains(k)) << clock << " " << k;
      EXPECT_GE(j["stages_ms"][clock][k]["p95"].get<double>(),
                j["stages_ms"][clock][k]["median"].get<double>());
    }
  }
  EXPECT_NE(s->BriefReport().find("cpu  time per image"), std::string::npos);
  // Deterministic: same bytes twice.
  RunOptions o2 = o;
  o2.out_path = dir + "/b.txt";
  o2.timing_json_path.clear();
  ASSERT_TRUE(RunEstimator(o2, log).ok());
  EXPECT_EQ(ReadAll(o.out_path), ReadAll(o2.out_path));
}

TEST_F(RunTest, GroundTruthInitializationStartsAtTheFirstImage) {
  NV_REQUIRE_SHARED(dataset, "data/euroc_v1_01_start");
  const std::string dir = testkit::MakeTempDir("run_gt");
  RunOptions o = Base(dataset, dir + "/gt.txt");
  o.init = InitMode::kGroundTruth;
  std::ostringstream log;
  auto s = RunEstimator(o, log);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_GE(s->num_poses, 94);
  auto est = ReadTumTrajectory(o.out_path);
  auto gt = ReadAslGroundTruthCsv(dataset + "/mav0/state_groundtruth_estimate0/data.csv");
  ASSERT_TRUE(est.ok() && gt.ok());
  // Starts at the ground truth and stays there (the MAV is still).
  double max_err = 0;
  for (const StampedPose& p : *est) {
    max_err = std::max(max_err, (p.T_world_body.p() - gt->front().T_world_imu.p()).norm());
  }
  EXPECT_LT(max_err, 0.03);
}

TEST_F(RunTest, ErrorsNameTheFileOrOption) {
  NV_REQUIRE_SHARED(dataset, "data/euroc_v1_01_start");
  const std::string dir = testkit::MakeTempDir("run_err");
  std::ostringstream log;
  RunOptions o = Base("/nonexistent/dataset", dir + "/x.txt");
  auto r = RunEstimator(o, log);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("/nonexistent/dataset"), std::string::npos);
  // Default calibration paths do not exist in the excerpt.
  o = Base(dataset, dir + "/x.txt");
  o.calib_path.clear();
  r = RunEstimator(o, log);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("kalibr_imucam_chain.yaml"), std::string::npos)
      << r.status().message();
  // A bad config key names the key path.
  const std::string cfg = dir + "/bad.yaml";
  std::ofstream(cfg) << "msckf: {pixel_sigmaa: 1}\n";
  o = Base(dataset, dir + "/x.txt");
  o.config_path = cfg;
  r = RunEstimator(o, log);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("msckf.pixel_sigmaa"), std::string::npos)
      << r.status().message();
  // A map session initialized statically is not in the map's world: "auto" does not read the
  // ground truth behind the user's back (nor assume the identity).
  o = Base(dataset, dir + "/x.txt");
  o.init = InitMode::kStatic;
  o.map_dir = dir + "/some_map";
  r = RunEstimator(o, log);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("--map-alignment auto needs --init gt"), std::string::npos)
      << r.status().message();
  o.map_alignment = "1 2 3 0 0 0 1";
  r = RunEstimator(o, log);
  EXPECT_NE(r.status().message().find("some_map"), std::string::npos)
      << "an explicit alignment passes the check (the missing map fails next): "
      << r.status().message();
  EXPECT_FALSE(ParseMapAlignment("1 2 3 0 0 0 2").ok()) << "not a unit quaternion";
  EXPECT_TRUE(ParseMapAlignment("identity").ok());
  EXPECT_FALSE(ParseInitMode("magic").ok());
  o = Base(dataset, "");
  EXPECT_FALSE(RunEstimator(o, log).ok());
}

TEST(StageStatsTest, MedianAndPercentile) {
  const StageStats s = ComputeStageStats({5, 1, 3, 2, 4, 6, 7, 8, 9, 10});
  EXPECT_DOUBLE_EQ(s.median, 5.5);
  EXPECT_DOUBLE_EQ(s.p95, 10);
  EXPECT_DOUBLE_EQ(s.mean, 5.5);
  EXPECT_DOUBLE_EQ(s.max, 10);
  EXPECT_DOUBLE_EQ(ComputeStageStats({}).median, 0.0);
}

}  // namespace
}  // namespace nerfvins::run
