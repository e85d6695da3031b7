// Runs the built nerfvins-eval binary on files in a temporary directory.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

struct CliRun {
  int rc = -1;
  std::string out, err;
};

std::string ReadAll(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

CliRun RunEvalCli(const std::string& dir, const std::string& args) {
  const std::string out = dir + "/stdout.txt", err = dir + "/stderr.txt";
  const std::string cmd =
      std::string("'") + NERFVINS_EVAL_EXE + "' " + args + " >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  CliRun r;
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadAll(out);
  r.err = ReadAll(err);
  return r;
}

// A helix-like loop at 100 Hz for 30 s.
struct Pose {
  double t;
  SE3d T;
};
std::vector<Pose> Trajectory(double t0) {
  std::vector<Pose> out;
  for (int k = 0; k < 3000; ++k) {
    const double t = 0.01 * k;
    out.push_back({t0 + t, SE3d(ExpQuat(Vec3(0.1 * std::sin(t), 0.0, 0.4 * t)),
                                Vec3(2.0 * std::cos(0.4 * t), 2.0 * std::sin(0.4 * t),
                                     1.0 + 0.3 * std::sin(0.9 * t)))});
  }
  return out;
}

void WriteTum(const std::string& path, const std::vector<Pose>& poses, bool with_cov) {
  std::ofstream f(path);
  f << "# timestamp(s) tx ty tz qx qy qz qw" << (with_cov ? " + 12 ov_eval covariance terms" : "")
    << "\n";
  char buf[512];
  for (const Pose& p : poses) {
    const Quat& q = p.T.q();
    std::snprintf(buf, sizeof(buf), "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f", p.t, p.T.p().x(),
                  p.T.p().y(), p.T.p().z(), q.x(), q.y(), q.z(), q.w());
    f << buf;
    if (with_cov) {  // orientation (rad^2) then position (m^2), upper triangles
      f << " 1e-4 0 0 1e-4 0 1e-4 4e-4 0 0 4e-4 0 4e-4";
    }
    f << "\n";
  }
}

void WriteEurocCsv(const std::string& path, const std::vector<Pose>& poses) {
  std::ofstream f(path);
  f << "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
       "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
       "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
       "b_a_RS_S_z [m s^-2]\n";
  char buf[512];
  for (const Pose& p : poses) {
    const Quat& q = p.T.q();
    std::snprintf(buf, sizeof(buf), "%lld,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f,0,0,0,0,0,0,0,0,0",
                  static_cast<long long>(std::llround(p.t * 1e9)), p.T.p().x(), p.T.p().y(),
                  p.T.p().z(), q.w(), q.x(), q.y(), q.z());
    f << buf << "\n";
  }
}

// The four numbers (rmse, mean, median, max) of the table row starting with
// `label`, or an empty vector when the row is missing.
std::vector<double> TableRow(const std::string& out, const std::string& label) {
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind(label, 0) != 0) continue;
    std::istringstream fields(line.substr(label.size()));
    std::vector<double> v;
    for (double x; fields >> x;) v.push_back(x);
    return v;
  }
  return {};
}

class EvalCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testkit::MakeTempDir("cli");
    const std::vector<Pose> gt = Trajectory(1000.0);
    WriteTum(dir_ + "/gt.txt", gt, false);
    // The estimate: another world frame (yaw + translation), 1 cm wobble,
    // stamps 2 ms late, covariance columns.
    const SE3d W(ExpQuat(Vec3(0, 0, 0.7)), Vec3(3.0, -1.0, 0.2));
    std::vector<Pose> est;
    for (size_t k = 0; k < gt.size(); ++k) {
      Pose p = gt[k];
      p.t += 0.002;
      p.T.set_p(p.T.p() + Vec3(0.01 * std::sin(0.05 * k), 0.0, 0.0));
      p.T = W * p.T;
      est.push_back(p);
    }
    WriteTum(dir_ + "/est.txt", est, true);
  }
  std::string dir_;
};

TEST_F(EvalCli, GroundTruthAgainstItselfPrintsZero) {
  const CliRun r = RunEvalCli(dir_, "--est " + dir_ + "/gt.txt --gt " + dir_ + "/gt.txt");
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_EQ(TableRow(r.out, "ATE pos [cm]"), std::vector<double>(4, 0.0)) << r.out;
  EXPECT_EQ(TableRow(r.out, "ATE rot [deg]"), std::vector<double>(4, 0.0)) << r.out;
  EXPECT_NE(r.out.find("3000 of 3000"), std::string::npos) << r.out;
}

TEST_F(EvalCli, WritesJsonAndPlot) {
  const std::string json = dir_ + "/report.json", png = dir_ + "/plot.png";
  const CliRun r =
      RunEvalCli(dir_, "--est " + dir_ + "/est.txt --gt " + dir_ + "/gt.txt --json " + json +
                           " --plot " + png + " --name cli-test --segments 1,2");
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  const std::vector<double> ate = TableRow(r.out, "ATE pos [cm]");
  ASSERT_EQ(ate.size(), 4u) << r.out;
  EXPECT_GT(ate[0], 0.5);
  EXPECT_NE(r.out.find("NEES"), std::string::npos);
  std::ifstream f(json);
  ASSERT_TRUE(f.good());
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_EQ(j["name"], "cli-test");
  EXPECT_EQ(j["association"]["num_associated"], 3000);
  EXPECT_EQ(j["rpe"].size(), 2u);
  // A 1 cm sine wobble along one axis: RMSE ~ 1/sqrt(2) cm after alignment.
  EXPECT_NEAR(j["ate"]["trans_cm"]["rmse"].get<double>(), 1.0 / std::sqrt(2.0), 0.05);
  EXPECT_TRUE(j["nees"]["available"].get<bool>());
  EXPECT_EQ(j["per_pose"]["t_s"].size(), 3000u);
  const cv::Mat img = cv::imread(png, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 1100);
}

TEST_F(EvalCli, EurocGroundTruthAndEveryAlignment) {
  WriteEurocCsv(dir_ + "/gt.csv", Trajectory(1000.0));
  for (const char* align : {"posyaw", "se3", "sim3", "none"}) {
    const CliRun r =
        RunEvalCli(dir_, "--est " + dir_ + "/gt.txt --gt " + dir_ + "/gt.csv --align " + align);
    ASSERT_EQ(r.rc, 0) << align << "\n" << r.out << r.err;
    EXPECT_NE(r.out.find(std::string("alignment ") + align), std::string::npos);
    EXPECT_EQ(TableRow(r.out, "ATE pos [cm]"), std::vector<double>(4, 0.0)) << r.out;
  }
}

TEST_F(EvalCli, ErrorsExitWithOneAndAClearMessage) {
  const std::string gt = dir_ + "/gt.txt";
  CliRun r = RunEvalCli(dir_, "--est " + dir_ + "/missing.txt --gt " + gt);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("missing.txt"), std::string::npos) << r.err;

  std::ofstream(dir_ + "/empty.txt") << "# nothing here\n";
  r = RunEvalCli(dir_, "--est " + dir_ + "/empty.txt --gt " + gt);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("empty.txt"), std::string::npos) << r.err;

  std::ofstream(dir_ + "/zero.txt").close();  // 0 bytes
  r = RunEvalCli(dir_, "--est " + gt + " --gt " + dir_ + "/zero.txt");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("zero.txt"), std::string::npos) << r.err;

  r = RunEvalCli(dir_, "--est " + gt + " --gt " + gt + " --max-dt soon");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--max-dt"), std::string::npos) << r.err;

  r = RunEvalCli(dir_, "--est " + gt + " --gt " + gt + " --align affine");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("unknown alignment 'affine'"), std::string::npos) << r.err;

  r = RunEvalCli(dir_, "--est " + gt + " --gt " + gt + " --segments 1,x");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--segments"), std::string::npos) << r.err;

  r = RunEvalCli(dir_, "--est " + gt + " --gt " + gt + " --max-dt -1");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("max_dt_s"), std::string::npos) << r.err;

  WriteTum(dir_ + "/late.txt", Trajectory(5000.0), false);
  r = RunEvalCli(dir_, "--est " + dir_ + "/late.txt --gt " + gt);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("none of the 3000 estimate poses"), std::string::npos) << r.err;

  std::vector<Pose> two = Trajectory(1000.0);
  two.resize(2);
  WriteTum(dir_ + "/two.txt", two, false);
  r = RunEvalCli(dir_, "--est " + dir_ + "/two.txt --gt " + gt + " --align se3");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("at least 3"), std::string::npos) << r.err;

  std::vector<Pose> still(50, Trajectory(1000.0)[0]);
  for (size_t k = 0; k < still.size(); ++k) still[k].t = 1000.0 + 0.01 * k;
  WriteTum(dir_ + "/still.txt", still, false);
  r = RunEvalCli(dir_, "--est " + dir_ + "/still.txt --gt " + dir_ + "/still.txt");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("degenerate"), std::string::npos) << r.err;
  r = RunEvalCli(dir_, "--est " + dir_ + "/still.txt --gt " + dir_ + "/still.txt --align none");
  EXPECT_EQ(r.rc, 0) << r.err;  // a stationary run is fine without alignment

  r = RunEvalCli(dir_, "--gt " + gt);
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("--est"), std::string::npos) << r.err;

  r = RunEvalCli(dir_, "--est " + gt + " --gt " + gt + " --json " + dir_ + "/no/dir/r.json");
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("no/dir/r.json"), std::string::npos) << r.err;
}

TEST_F(EvalCli, Help) {
  const CliRun r = RunEvalCli(dir_, "--help");
  EXPECT_EQ(r.rc, 0);
  for (const char* opt :
       {"--est", "--gt", "--align", "--segments", "--max-dt", "--json", "--plot", "--name"}) {
    EXPECT_NE(r.out.find(opt), std::string::npos) << opt << "\n" << r.out;
  }
}

TEST(EvalCliShared, RealTrajectoryAgainstItself) {
  NV_REQUIRE_SHARED(path, "data/trajectories/euroc_V1_01_easy.txt");
  const std::string dir = testkit::MakeTempDir("shared");
  const CliRun r =
      RunEvalCli(dir, "--est " + path + " --gt " + path + " --json " + dir + "/r.json");
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  std::ifstream f(dir + "/r.json");
  const nlohmann::json j = nlohmann::json::parse(f);
  EXPECT_LE(j["ate"]["trans_cm"]["max"].get<double>(), 1e-9);
  EXPECT_LE(j["ate"]["rot_deg"]["max"].get<double>(), 1e-9);
  EXPECT_GT(j["rpe"][4]["count"].get<int>(), 0);  // the flight is long enough for 16 m segments
}

}  // namespace
}  // namespace nerfvins
