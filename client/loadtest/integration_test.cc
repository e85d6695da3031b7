// The load test against a real in-process nerfvins server on loopback: short
// open-loop runs of the synthetic dataset (a device at rest before a textured
// plane), passes with re-opened sessions, errors counted by gRPC code, and the
// real-time verdict. Timing is never asserted except against bounds no real
// run can meet (a p99 of 1 us).
#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "client/loadtest/command.h"
#include "client/loadtest/loadtest.h"
#include "client/loadtest/testdata.h"
#include "server/service/server.h"
#include "server/service/session_factory.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::client::loadtest {
namespace {

struct InProcessServer {
  std::unique_ptr<service::LocalizationServer> server;
  std::string address;
};

service::ServerOptions TestOptions() {
  service::ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.plugins.host.use_env_path = false;
  o.plugins.host.search_dirs = {testkit::PluginDir()};
  o.plugins.default_descriptor = "";
  o.shutdown_deadline_s = 2.0;
  o.log_level = "warn";
  return o;
}

Result<InProcessServer> StartServer(const service::ServerOptions& options) {
  NV_ASSIGN_OR_RETURN(std::shared_ptr<const service::ServerResources> res,
                      service::PrepareServerResources(options));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<service::LocalizationServer> srv,
                      service::LocalizationServer::Start(res));
  InProcessServer s;
  s.address = "127.0.0.1:" + std::to_string(srv->port());
  s.server = std::move(srv);
  return s;
}

class LoadtestIntegrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testkit::MakeTempDir("loadtest_integration"));
    service::testing::SyntheticStreamOptions so;
    so.width = 160;
    so.height = 120;
    so.imu_rate_hz = 400;
    so.cam_rate_hz = 30;
    so.duration_s = 1.5;
    ASSERT_TRUE(WriteSyntheticAslDataset(*dir_, so).ok());
    DatasetOptions d;
    d.dir = *dir_;
    Result<std::shared_ptr<const LoadTestDataset>> ds = LoadDataset(d, false);
    ASSERT_TRUE(ds.ok()) << ds.status().ToString();
    dataset_ = new std::shared_ptr<const LoadTestDataset>(*ds);
    // A second device: 15 Hz frames (a schedule distinguishable from the first's).
    dir15_ = new std::string(testkit::MakeTempDir("loadtest_integration_15hz"));
    so.cam_rate_hz = 15;
    ASSERT_TRUE(WriteSyntheticAslDataset(*dir15_, so).ok());
    d.dir = *dir15_;
    Result<std::shared_ptr<const LoadTestDataset>> ds15 = LoadDataset(d, false);
    ASSERT_TRUE(ds15.ok()) << ds15.status().ToString();
    dataset15_ = new std::shared_ptr<const LoadTestDataset>(*ds15);
  }
  static void TearDownTestSuite() {
    delete dataset_;
    delete dir_;
    delete dataset15_;
    delete dir15_;
  }
  void SetUp() override {
    ASSERT_NE(dataset_, nullptr);
    Result<InProcessServer> s = StartServer(TestOptions());
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(*s);
  }
  void TearDown() override {
    if (server_.server) server_.server->Shutdown();
  }
  LoadTestOptions Options(int sessions, double duration_s) const {
    LoadTestOptions o;
    o.connect.address = server_.address;
    o.sessions = sessions;
    o.duration_s = duration_s;
    o.progress = false;
    return o;
  }

  static std::string* dir_;
  static std::shared_ptr<const LoadTestDataset>* dataset_;
  static std::string* dir15_;
  static std::shared_ptr<const LoadTestDataset>* dataset15_;
  InProcessServer server_;
};
std::string* LoadtestIntegrationTest::dir_ = nullptr;
std::shared_ptr<const LoadTestDataset>* LoadtestIntegrationTest::dataset_ = nullptr;
std::string* LoadtestIntegrationTest::dir15_ = nullptr;
std::shared_ptr<const LoadTestDataset>* LoadtestIntegrationTest::dataset15_ = nullptr;

// Frames of `schedule` due before `duration_ns` for a slot staggered by
// frame_period * slot / n (one pass: the datasets are longer than the runs).
int64_t FramesDue(const Schedule& schedule, int slot, int n, int64_t duration_ns) {
  const int64_t stagger_ns = schedule.frame_period_ns * slot / n;
  int64_t count = 0;
  for (int64_t off : schedule.frame_offset_ns)
    if (stagger_ns + off < duration_ns) ++count;
  return count;
}

TEST_F(LoadtestIntegrationTest, TwoSessionsGetTheirPosesBack) {
  RealTimeCriteria c;
  Result<RunReport> r = RunLoadTest(Options(2, 1.0), *dataset_, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->errors.empty()) << FormatTable({*r}, c);
  EXPECT_EQ(r->sessions_opened, 2);
  // 1 s of a 30 Hz schedule per session (the dataset is longer: one pass, cropped).
  EXPECT_GE(r->frames_scheduled, 2 * 29);
  EXPECT_LE(r->frames_scheduled, 2 * 31);
  EXPECT_EQ(r->frames_sent, r->frames_scheduled);
  EXPECT_GT(r->poses_received, 0);
  EXPECT_EQ(r->poses_received + r->frames_without_pose, r->frames_scheduled);
  EXPECT_EQ(r->latency.count, r->poses_received);
  EXPECT_GT(r->latency.p50, 0.0);
  EXPECT_GE(r->latency.p99, r->latency.p50);
  EXPECT_GE(r->latency.max, r->latency.p99);
  // The server's own latency is part of the end-to-end latency.
  EXPECT_LE(r->server_latency.p50, r->latency.max);
  EXPECT_GT(r->bytes_per_s, 0.0);
  // Both sessions were alive for the end-of-schedule GetStatus.
  EXPECT_EQ(r->server_cpu.sessions_matched, 2);
  EXPECT_GT(r->server_cpu.frames_processed, 0);
  EXPECT_GT(r->server_cpu.estimator_cpu_s, 0.0);
}

TEST_F(LoadtestIntegrationTest, SessionIStreamsDatasetIModK) {
  RealTimeCriteria c;
  const DatasetList both = {*dataset_, *dataset15_};
  LoadTestOptions o = Options(3, 1.0);
  Result<RunReport> r = RunLoadTest(o, both, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->errors.empty()) << FormatTable({*r}, c);
  EXPECT_EQ(r->sessions_opened, 3);
  // Sessions 0 and 2 stream the 30 Hz dataset, session 1 the 15 Hz one.
  const Schedule s30 = BuildSchedule(**dataset_, o.imu_batch, 1.0);
  const Schedule s15 = BuildSchedule(**dataset15_, o.imu_batch, 1.0);
  const int64_t d_ns = 1'000'000'000;
  const int64_t expected =
      FramesDue(s30, 0, 3, d_ns) + FramesDue(s15, 1, 3, d_ns) + FramesDue(s30, 2, 3, d_ns);
  EXPECT_EQ(r->frames_scheduled, expected);
  // (All three on the 30 Hz dataset would schedule about 15 frames more.)
  EXPECT_GE(FramesDue(s30, 1, 3, d_ns) - FramesDue(s15, 1, 3, d_ns), 10);
  EXPECT_EQ(r->frames_sent, r->frames_scheduled);
  // Poses are matched by the camera stamps of each session's own dataset.
  EXPECT_GT(r->poses_received, 0);
  EXPECT_EQ(r->poses_received + r->frames_without_pose, r->frames_scheduled);
  EXPECT_EQ(r->server_cpu.sessions_matched, 3);

  const nlohmann::json j = nlohmann::json::parse(ToJson({*r}, c, o, both, std::nullopt));
  ASSERT_EQ(j["config"]["datasets"].size(), 2u);
  EXPECT_EQ(j["config"]["datasets"][0]["dir"], *dir_);
  EXPECT_EQ(j["config"]["datasets"][1]["dir"], *dir15_);
  EXPECT_NEAR(j["config"]["datasets"][1]["frame_rate_hz"].get<double>(), 15.0, 0.1);

  Result<RunReport> none = RunLoadTest(o, DatasetList{}, c);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kInvalidArgument);
  Result<RunReport> null_entry = RunLoadTest(o, DatasetList{*dataset_, nullptr}, c);
  ASSERT_FALSE(null_entry.ok());
  EXPECT_NE(null_entry.status().message().find("dataset 1"), std::string::npos)
      << null_entry.status().ToString();
}

// The subcommand as nerfvins-client registers it: a --sessions list runs one
// test per N, --dataset takes several folders, --json holds every run.
TEST_F(LoadtestIntegrationTest, CommandRunsASessionListOverSeveralDatasets) {
  const std::string json = testkit::MakeTempDir("loadtest_cli") + "/out.json";
  CLI::App app{"test"};
  int exit_code = -1;
  AddLoadtestCommand(app, &exit_code);
  std::vector<std::string> args = {"loadtest",   "--server", server_.address, "--dataset",
                                   *dir_,        *dir15_,    "--sessions",    "1,2",
                                   "--duration", "0.5",      "--cooldown",    "0",
                                   "--json",     json,       "--quiet"};
  std::reverse(args.begin(), args.end());  // CLI11 parses a reversed vector
  ASSERT_NO_THROW(app.parse(args));
  EXPECT_EQ(exit_code, 0);
  std::ifstream in(json);
  ASSERT_TRUE(in) << json;
  std::stringstream ss;
  ss << in.rdbuf();
  const nlohmann::json j = nlohmann::json::parse(ss.str());
  ASSERT_EQ(j["runs"].size(), 2u) << j.dump(2);
  EXPECT_EQ(j["runs"][0]["sessions"], 1);
  EXPECT_EQ(j["runs"][1]["sessions"], 2);
  EXPECT_EQ(j["runs"][1]["sessions_opened"], 2);
  EXPECT_EQ(j["config"]["datasets"].size(), 2u);

  // Bad values are refused before anything runs (exit 2).
  CLI::App bad{"test"};
  int bad_code = -1;
  AddLoadtestCommand(bad, &bad_code);
  std::vector<std::string> bad_args = {"loadtest", "--server",   server_.address, "--dataset",
                                       *dir_,      "--sessions", "2,0",           "--quiet"};
  std::reverse(bad_args.begin(), bad_args.end());
  ASSERT_NO_THROW(bad.parse(bad_args));
  EXPECT_EQ(bad_code, 2);
}

TEST_F(LoadtestIntegrationTest, AShortDatasetIsReplayedWithNewSessions) {
  RealTimeCriteria c;
  // 1.5 s of data, 2.5 s of schedule: two passes per session.
  Result<RunReport> r = RunLoadTest(Options(1, 2.5), *dataset_, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->errors.empty()) << FormatTable({*r}, c);
  EXPECT_EQ(r->sessions_opened, 2);
  EXPECT_GE(r->frames_scheduled, 72);  // 2.5 s at 30 Hz, less one frame period per pass
  EXPECT_LE(r->frames_scheduled, 76);
  EXPECT_EQ(r->frames_sent, r->frames_scheduled);
  EXPECT_GT(r->poses_received, 0);
  EXPECT_EQ(r->poses_received + r->frames_without_pose, r->frames_scheduled);
}

TEST_F(LoadtestIntegrationTest, AnImpossibleBoundDoesNotHoldRealTime) {
  RealTimeCriteria c;
  c.max_p99_ms = 0.001;
  Result<RunReport> r = RunLoadTest(Options(1, 0.5), *dataset_, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->holds_real_time);
  EXPECT_NE(r->verdict.find("p99"), std::string::npos) << r->verdict;
}

TEST_F(LoadtestIntegrationTest, ErrorsAreCountedByCode) {
  server_.server->Shutdown();
  service::ServerOptions o = TestOptions();
  o.auth.tokens = {"right-token-0123456789"};
  Result<InProcessServer> s = StartServer(o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  server_ = std::move(*s);
  LoadTestOptions lo = Options(3, 0.5);
  lo.connect.token = "wrong-token-0123456789";
  RealTimeCriteria c;
  Result<RunReport> r = RunLoadTest(lo, *dataset_, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->errors.count("UNAUTHENTICATED"), 1u) << FormatTable({*r}, c);
  EXPECT_EQ(r->errors.at("UNAUTHENTICATED"), 3);
  EXPECT_EQ(r->poses_received, 0);
  EXPECT_EQ(r->frames_sent, 0);
  EXPECT_FALSE(r->holds_real_time);
  EXPECT_NE(r->verdict.find("3 session error(s)"), std::string::npos) << r->verdict;
}

TEST_F(LoadtestIntegrationTest, SessionsAboveTheServerCapAreResourceExhausted) {
  server_.server->Shutdown();
  service::ServerOptions o = TestOptions();
  o.max_sessions = 1;
  Result<InProcessServer> s = StartServer(o);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  server_ = std::move(*s);
  RealTimeCriteria c;
  Result<RunReport> r = RunLoadTest(Options(2, 0.5), *dataset_, c);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->errors.count("RESOURCE_EXHAUSTED"), 1u) << FormatTable({*r}, c);
  EXPECT_EQ(r->errors.at("RESOURCE_EXHAUSTED"), 1);
  EXPECT_EQ(r->sessions_opened, 1);
  EXPECT_GT(r->poses_received, 0);
  EXPECT_FALSE(r->holds_real_time);

  // find-max is capped by the server's max_sessions.
  Result<FindMaxReport> fm = RunFindMax(Options(1, 0.5), *dataset_, c, 64, 0.0);
  ASSERT_TRUE(fm.ok()) << fm.status().ToString();
  EXPECT_EQ(fm->cap, 1);
  ASSERT_EQ(fm->trials.size(), 1u);
  EXPECT_EQ(fm->trials[0].sessions, 1);
  EXPECT_EQ(fm->max_sessions_holding, fm->trials[0].holds_real_time ? 1 : 0);
  const nlohmann::json j =
      nlohmann::json::parse(ToJson(fm->trials, c, Options(1, 0.5), **dataset_, *fm));
  EXPECT_EQ(j["find_max"]["cap"], 1);
}

TEST_F(LoadtestIntegrationTest, NoServerIsUnavailable) {
  const std::string address = server_.address;
  server_.server->Shutdown();
  server_.server.reset();
  LoadTestOptions o = Options(1, 0.5);
  o.connect.address = address;
  o.connect.connect_timeout_s = 1.0;
  Result<RunReport> r = RunLoadTest(o, *dataset_, RealTimeCriteria());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnavailable) << r.status().ToString();
}

}  // namespace
}  // namespace nerfvins::client::loadtest
