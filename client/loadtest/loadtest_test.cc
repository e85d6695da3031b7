// Unit tests of the load test: percentiles, the real-time criterion, the
// find-max search, the open-loop schedule, the dataset loader and the JSON.
#include "client/loadtest/loadtest.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>

#include "client/loadtest/testdata.h"
#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::client::loadtest {
namespace {

namespace fs = std::filesystem;

TEST(LoadtestPercentileTest, NearestRank) {
  std::vector<double> v(100);
  std::iota(v.begin(), v.end(), 1.0);  // 1..100
  EXPECT_EQ(Percentile(v, 50), 50.0);
  EXPECT_EQ(Percentile(v, 90), 90.0);
  EXPECT_EQ(Percentile(v, 99), 99.0);
  EXPECT_EQ(Percentile(v, 99.5), 100.0);
  EXPECT_EQ(Percentile(v, 100), 100.0);
  EXPECT_EQ(Percentile(v, 0), 1.0);
  // 10 values: p99 is the largest (rank ceil(9.9) = 10), p50 the 5th.
  std::vector<double> w = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(Percentile(w, 99), 10.0);
  EXPECT_EQ(Percentile(w, 50), 5.0);
  EXPECT_EQ(Percentile(w, 51), 6.0);
  EXPECT_EQ(Percentile({7.0}, 99), 7.0);
  EXPECT_TRUE(std::isnan(Percentile({}, 50)));
}

TEST(LoadtestPercentileTest, SummarizeSortsAndAverages) {
  LatencySummary s = Summarize({5, 1, 4, 2, 3});
  EXPECT_EQ(s.count, 5);
  EXPECT_EQ(s.p50, 3.0);
  EXPECT_EQ(s.p99, 5.0);
  EXPECT_EQ(s.max, 5.0);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  LatencySummary e = Summarize({});
  EXPECT_EQ(e.count, 0);
  EXPECT_TRUE(std::isnan(e.p99));
}

RunReport GoodRun() {
  RunReport r;
  r.sessions = 4;
  r.duration_s = 10;
  r.frames_scheduled = 1200;
  r.frames_sent = 1200;
  r.poses_received = 1195;
  r.frames_without_pose = 5;
  r.drop_percent = 100.0 * 5 / 1200;
  r.latency = Summarize({10, 12, 20, 30, 45});
  return r;
}

TEST(LoadtestCriteriaTest, HoldsWhenAllThreeConditionsHold) {
  RealTimeCriteria c;
  RunReport r = GoodRun();
  EvaluateRealTime(c, &r);
  EXPECT_TRUE(r.holds_real_time) << r.verdict;
  EXPECT_NE(r.verdict.find("holds real time"), std::string::npos);
}

TEST(LoadtestCriteriaTest, P99AboveTheBoundFails) {
  RealTimeCriteria c;
  c.max_p99_ms = 40;
  RunReport r = GoodRun();
  EvaluateRealTime(c, &r);
  EXPECT_FALSE(r.holds_real_time);
  EXPECT_NE(r.verdict.find("p99 45.0 ms > 40 ms"), std::string::npos) << r.verdict;
}

TEST(LoadtestCriteriaTest, DropsAboveTheBoundFail) {
  RealTimeCriteria c;
  c.max_drop_percent = 0.1;
  RunReport r = GoodRun();
  EvaluateRealTime(c, &r);
  EXPECT_FALSE(r.holds_real_time);
  EXPECT_NE(r.verdict.find("drops 0.42 % > 0.1 %"), std::string::npos) << r.verdict;
}

TEST(LoadtestCriteriaTest, ErrorsAndUnsentFramesFail) {
  RealTimeCriteria c;
  RunReport r = GoodRun();
  r.errors["UNAVAILABLE"] = 1;
  EvaluateRealTime(c, &r);
  EXPECT_FALSE(r.holds_real_time);
  EXPECT_NE(r.verdict.find("1 session error(s)"), std::string::npos) << r.verdict;

  r = GoodRun();
  r.frames_sent = 1100;
  EvaluateRealTime(c, &r);
  EXPECT_FALSE(r.holds_real_time);
  EXPECT_NE(r.verdict.find("100 scheduled frame(s) not sent"), std::string::npos) << r.verdict;

  r = GoodRun();
  r.latency = Summarize({});
  EvaluateRealTime(c, &r);
  EXPECT_FALSE(r.holds_real_time);
  EXPECT_NE(r.verdict.find("no pose received"), std::string::npos) << r.verdict;
}

TEST(LoadtestCriteriaTest, ValidateAndDefinitionNameTheBounds) {
  RealTimeCriteria c;
  EXPECT_TRUE(c.Validate().ok());
  const std::string d = RealTimeDefinition(c);
  EXPECT_NE(d.find("<= 50 ms"), std::string::npos) << d;
  EXPECT_NE(d.find("<= 1 %"), std::string::npos) << d;
  EXPECT_NE(d.find("scheduled send time"), std::string::npos) << d;
  c.max_p99_ms = 0;
  EXPECT_NE(c.Validate().message().find("--max-p99-ms"), std::string::npos);
  c = RealTimeCriteria();
  c.max_drop_percent = 101;
  EXPECT_NE(c.Validate().message().find("--max-drop-percent"), std::string::npos);
}

TEST(LoadtestFindMaxTest, FindsTheThresholdForEveryThreshold) {
  for (int cap : {1, 7, 64}) {
    for (int threshold = 0; threshold <= 70; ++threshold) {
      std::vector<int> tried;
      Result<int> r = FindMaxSessions(
          cap, [&](int n) -> Result<bool> { return n <= threshold; }, &tried);
      ASSERT_TRUE(r.ok());
      EXPECT_EQ(*r, std::min(threshold, cap)) << "cap " << cap << " threshold " << threshold;
      // Never tries above the cap, never twice the same N.
      std::set<int> unique(tried.begin(), tried.end());
      EXPECT_EQ(unique.size(), tried.size());
      for (int n : tried) EXPECT_LE(n, cap);
    }
  }
}

TEST(LoadtestFindMaxTest, DoublesThenBisects) {
  std::vector<int> tried;
  Result<int> r = FindMaxSessions(
      64, [](int n) -> Result<bool> { return n <= 5; }, &tried);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, 5);
  EXPECT_EQ(tried, (std::vector<int>{1, 2, 4, 8, 6, 5}));
  tried.clear();
  r = FindMaxSessions(
      64, [](int) -> Result<bool> { return false; }, &tried);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, 0);
  EXPECT_EQ(tried, (std::vector<int>{1}));
}

TEST(LoadtestFindMaxTest, TrialErrorsPropagate) {
  Result<int> r = FindMaxSessions(8, [](int n) -> Result<bool> {
    if (n == 4) return UnavailableError("server gone");
    return true;
  });
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnavailable);
  EXPECT_FALSE(FindMaxSessions(0, [](int) -> Result<bool> { return true; }).ok());
}

// A dataset in memory: IMU at `imu_hz`, frames at `cam_hz`, offset `offset_s`.
LoadTestDataset MakeDataset(double imu_hz, double cam_hz, double seconds, double offset_s) {
  LoadTestDataset ds;
  ds.camera.time_offset_s = offset_s;
  const int64_t t0 = 1'000'000'000;
  const int64_t dt_imu = static_cast<int64_t>(std::llround(1e9 / imu_hz));
  const int64_t dt_cam = static_cast<int64_t>(std::llround(1e9 / cam_hz));
  for (int64_t t = t0; t <= t0 + SecToNs(seconds); t += dt_imu) {
    ImuSample s;
    s.t_ns = t;
    ds.imu.push_back(s);
  }
  for (int64_t t = t0 + dt_cam; t + SecToNs(offset_s) <= ds.imu.back().t_ns; t += dt_cam) {
    EncodedFrame f;
    f.t_ns = t;
    f.data.t_ns = t;
    ds.frames.push_back(f);
  }
  ds.t0_ns = t0;
  ds.frame_rate_hz = cam_hz;
  ds.imu_rate_hz = imu_hz;
  return ds;
}

void CheckScheduleInvariants(const LoadTestDataset& ds, const Schedule& s, int imu_batch,
                             double rate) {
  const int64_t offset_ns = SecToNs(ds.camera.time_offset_s);
  int next_imu = 0;
  int next_frame = 0;
  int64_t last_offset = -1;
  for (const ScheduleStep& st : s.steps) {
    EXPECT_GE(st.offset_ns, last_offset);
    last_offset = st.offset_ns;
    EXPECT_EQ(st.imu_begin, next_imu);
    EXPECT_GE(st.imu_end, st.imu_begin);
    next_imu = st.imu_end;
    if (st.frame < 0) {
      // An IMU-only step: a full batch (the last one may be shorter), due at its last sample.
      EXPECT_LE(st.imu_end - st.imu_begin, imu_batch);
      ASSERT_GT(st.imu_end, st.imu_begin);
      EXPECT_EQ(st.offset_ns, std::llround((ds.imu[st.imu_end - 1].t_ns - ds.t0_ns) / rate));
      continue;
    }
    EXPECT_EQ(st.frame, next_frame++);
    const int64_t t_frame_imu = ds.frames[st.frame].t_ns + offset_ns;
    // Every IMU sample up to the frame's imu time is sent before it, none after it.
    if (st.imu_end > 0) {
      EXPECT_LE(ds.imu[st.imu_end - 1].t_ns, t_frame_imu);
    }
    if (st.imu_end < static_cast<int>(ds.imu.size())) {
      EXPECT_GT(ds.imu[st.imu_end].t_ns, t_frame_imu);
    }
    EXPECT_EQ(st.offset_ns, std::llround((t_frame_imu - ds.t0_ns) / rate));
    EXPECT_EQ(s.frame_offset_ns[st.frame], st.offset_ns);
    EXPECT_EQ(s.frame_of_t_ns.at(ds.frames[st.frame].t_ns), st.frame);
  }
  EXPECT_EQ(next_imu, static_cast<int>(ds.imu.size()));
  EXPECT_EQ(next_frame, static_cast<int>(ds.frames.size()));
  EXPECT_EQ(s.frame_period_ns, std::llround(1e9 / (ds.frame_rate_hz * rate)));
  EXPECT_EQ(s.pass_period_ns, s.steps.back().offset_ns + s.frame_period_ns);
}

TEST(LoadtestScheduleTest, SensorRateOrderAndBatches) {
  const LoadTestDataset ds = MakeDataset(400, 30, 2.0, 0.0);
  for (int batch : {1, 10, 20}) {
    SCOPED_TRACE(batch);
    Schedule s = BuildSchedule(ds, batch, 1.0);
    CheckScheduleInvariants(ds, s, batch, 1.0);
  }
  // Real time: the last frame is due ~2 s after the start.
  Schedule s = BuildSchedule(ds, 10, 1.0);
  EXPECT_NEAR(NsToSec(s.frame_offset_ns.back()), NsToSec(ds.frames.back().t_ns - ds.t0_ns), 1e-9);
}

TEST(LoadtestScheduleTest, TimeOffsetAndRate) {
  // t_imu = t_cam + 5 ms; twice real time halves every offset.
  const LoadTestDataset ds = MakeDataset(400, 30, 1.0, 0.005);
  Schedule s1 = BuildSchedule(ds, 10, 1.0);
  Schedule s2 = BuildSchedule(ds, 10, 2.0);
  CheckScheduleInvariants(ds, s1, 10, 1.0);
  CheckScheduleInvariants(ds, s2, 10, 2.0);
  for (size_t k = 0; k < ds.frames.size(); ++k)
    EXPECT_NEAR(static_cast<double>(s2.frame_offset_ns[k]), s1.frame_offset_ns[k] / 2.0, 1.0);
}

TEST(LoadtestOptionsTest, ValidateNamesTheFlag) {
  LoadTestOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.sessions = 0;
  EXPECT_NE(o.Validate().message().find("--sessions"), std::string::npos);
  o = LoadTestOptions();
  o.duration_s = -1;
  EXPECT_NE(o.Validate().message().find("--duration"), std::string::npos);
  o = LoadTestOptions();
  o.rate = 0;
  EXPECT_NE(o.Validate().message().find("--rate"), std::string::npos);
  o = LoadTestOptions();
  o.imu_batch = 0;
  EXPECT_NE(o.Validate().message().find("--imu-batch"), std::string::npos);
  EXPECT_FALSE(ParseWireEncoding("png").ok());
  EXPECT_EQ(*ParseWireEncoding("raw"), WireEncoding::kRaw);
}

class LoadtestDatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testkit::MakeTempDir("loadtest_dataset");
    service::testing::SyntheticStreamOptions so;
    so.width = 160;
    so.height = 120;
    so.imu_rate_hz = 400;
    so.cam_rate_hz = 30;
    so.duration_s = 2.0;
    stream_options_ = so;
    ASSERT_TRUE(WriteSyntheticAslDataset(dir_, so).ok());
  }
  std::string dir_;
  service::testing::SyntheticStreamOptions stream_options_;
};

TEST_F(LoadtestDatasetTest, LoadsJpegAndRaw) {
  DatasetOptions o;
  o.dir = dir_;
  Result<std::shared_ptr<const LoadTestDataset>> jpeg = LoadDataset(o, false);
  ASSERT_TRUE(jpeg.ok()) << jpeg.status().ToString();
  const service::testing::SyntheticStream truth =
      service::testing::MakeSyntheticStream(stream_options_);
  ASSERT_EQ((*jpeg)->frames.size(), truth.frame_t_ns.size());
  EXPECT_EQ((*jpeg)->imu.size(), truth.imu.size());
  EXPECT_NEAR((*jpeg)->frame_rate_hz, 30.0, 0.1);
  EXPECT_NEAR((*jpeg)->imu_rate_hz, 400.0, 0.5);
  EXPECT_EQ((*jpeg)->frames[0].data.encoding, FrameEncoding::kJpeg);
  EXPECT_GT((*jpeg)->frames[0].wire_bytes,
            static_cast<int64_t>((*jpeg)->frames[0].data.data.size()));
  EXPECT_GT((*jpeg)->imu_sample_wire_bytes, 0);
  // --init gt: the last ground-truth sample (here at every IMU stamp, 2.5 ms
  // apart) at or before the first frame's imu time (GroundTruthInitialState,
  // the rule of nerfvins-run and nerfvins-client stream).
  ASSERT_TRUE((*jpeg)->initial_state.has_value());
  EXPECT_LE((*jpeg)->initial_state->t_ns, truth.frame_t_ns.front());
  EXPECT_GT((*jpeg)->initial_state->t_ns, truth.frame_t_ns.front() - 2'500'000);

  o.encoding = WireEncoding::kRaw;
  o.init = "static";
  Result<std::shared_ptr<const LoadTestDataset>> raw = LoadDataset(o, false);
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  EXPECT_FALSE((*raw)->initial_state.has_value());
  const FrameData& f = (*raw)->frames[0].data;
  EXPECT_EQ(f.encoding, FrameEncoding::kMono8);
  ASSERT_EQ(f.data.size(), static_cast<size_t>(160 * 120));
  EXPECT_EQ(0, std::memcmp(f.data.data(), truth.image.data, f.data.size()));
}

TEST_F(LoadtestDatasetTest, CropsToTheDuration) {
  DatasetOptions o;
  o.dir = dir_;
  o.max_duration_s = 1.0;
  Result<std::shared_ptr<const LoadTestDataset>> ds = LoadDataset(o, false);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_LT(NsToSec((*ds)->span_ns), 1.0);
  EXPECT_NEAR(static_cast<double>((*ds)->frames.size()), 29.0, 1.0);
  for (const EncodedFrame& f : (*ds)->frames) EXPECT_LT(f.t_ns - (*ds)->t0_ns, SecToNs(1.0));
}

TEST_F(LoadtestDatasetTest, ErrorsNameTheFile) {
  DatasetOptions o;
  o.dir = dir_ + "/nope";
  Result<std::shared_ptr<const LoadTestDataset>> ds = LoadDataset(o, false);
  ASSERT_FALSE(ds.ok());
  EXPECT_NE(ds.status().message().find("nope"), std::string::npos) << ds.status().message();

  // A frame whose size disagrees with the calibration.
  o.dir = dir_;
  CameraCalibration wrong = service::testing::MakeSyntheticStream(stream_options_).calibration;
  wrong.camera =
      *Camera::Create(200, 100, 100, 100, 99.5, 49.5, DistortionModel::kNone, Vec4::Zero());
  const std::string cc = dir_ + "/wrong_camchain.yaml";
  ASSERT_TRUE(WriteKalibrCamchain(cc, wrong).ok());
  o.camchain = cc;
  ds = LoadDataset(o, false);
  ASSERT_FALSE(ds.ok());
  EXPECT_NE(ds.status().message().find("160x120"), std::string::npos) << ds.status().message();
  EXPECT_NE(ds.status().message().find("wrong_camchain.yaml"), std::string::npos)
      << ds.status().message();

  // --init gt without ground truth.
  o.camchain.clear();
  fs::remove_all(fs::path(dir_) / "mav0" / "state_groundtruth_estimate0");
  ds = LoadDataset(o, false);
  ASSERT_FALSE(ds.ok());
  EXPECT_EQ(ds.status().code(), StatusCode::kNotFound);
  EXPECT_NE(ds.status().message().find("--init static"), std::string::npos)
      << ds.status().message();
}

TEST(LoadtestJsonTest, RoundTripsAndWritesNullForNaN) {
  RunReport r = GoodRun();
  r.errors["UNAUTHENTICATED"] = 2;
  r.server_latency = Summarize({});  // NaN
  RealTimeCriteria c;
  EvaluateRealTime(c, &r);
  LoadTestOptions o;
  LoadTestDataset ds = MakeDataset(400, 30, 1.0, 0.0);
  FindMaxReport fm;
  fm.max_sessions_holding = 4;
  fm.cap = 64;
  fm.trials = {r};
  const nlohmann::json j = nlohmann::json::parse(ToJson({r}, c, o, ds, fm));
  EXPECT_EQ(j["runs"].size(), 1u);
  EXPECT_EQ(j["runs"][0]["sessions"], 4);
  EXPECT_EQ(j["runs"][0]["latency_ms"]["p99"], 45.0);
  EXPECT_TRUE(j["runs"][0]["server_latency_ms"]["p99"].is_null());
  EXPECT_EQ(j["runs"][0]["errors"]["UNAUTHENTICATED"], 2);
  EXPECT_EQ(j["runs"][0]["holds_real_time"], false);
  EXPECT_EQ(j["find_max"]["max_sessions_holding_real_time"], 4);
  EXPECT_EQ(j["criteria"]["max_p99_ms"], 50.0);
  EXPECT_NE(j["definition"]["holds_real_time"].get<std::string>().find("<= 50 ms"),
            std::string::npos);
  const std::string table = FormatTable({r}, c);
  EXPECT_NE(table.find("p99ms"), std::string::npos);
  EXPECT_NE(table.find("UNAUTHENTICATED: 2"), std::string::npos) << table;
}

}  // namespace
}  // namespace nerfvins::client::loadtest
