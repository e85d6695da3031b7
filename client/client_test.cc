// The client library against an in-process server on a free loopback port.
#include "nerfvins/client.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "nerfvins/client_proto.h"
#include "server/service/server.h"
#include "server/service/session_factory.h"
#include "server/service/testing/synthetic_stream.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::client {
namespace {

using service::testing::MakeSyntheticStream;
using service::testing::SyntheticStream;

struct Fixture {
  Fixture() {
    service::ServerOptions o;
    o.listen = "127.0.0.1:0";
    o.plugins.host.use_env_path = false;
    o.plugins.default_descriptor = "";
    o.log_level = "warn";
    auto res = service::PrepareServerResources(o);
    EXPECT_TRUE(res.ok()) << res.status().ToString();
    auto srv = service::LocalizationServer::Start(*res);
    EXPECT_TRUE(srv.ok()) << srv.status().ToString();
    server = std::move(*srv);
    ConnectOptions co;
    co.address = "127.0.0.1:" + std::to_string(server->port());
    auto c = Client::Connect(co);
    EXPECT_TRUE(c.ok()) << c.status().ToString();
    client = std::move(*c);
  }
  std::unique_ptr<service::LocalizationServer> server;
  std::unique_ptr<Client> client;
};

SessionOptions Options(const SyntheticStream& s) {
  SessionOptions o;
  o.camera = s.calibration;
  o.imu_noise = s.noise;
  InitialState init;
  init.t_ns = s.initial_state.t_ns;
  init.T_world_imu = s.initial_state.T_world_imu;
  o.initial_state = init;
  o.lossless = true;
  o.client_name = "client_test";
  o.imu_batch_size = 7;
  return o;
}

SyntheticStream Data(double seconds) {
  service::testing::SyntheticStreamOptions o;
  o.duration_s = seconds;
  return MakeSyntheticStream(o);
}

TEST(Client, ResolveBearerTokenOrderAndWarnings) {
  const std::string dir = ::testing::TempDir();
  const std::string file = dir + "/nv_token_test.txt";
  { std::ofstream(file) << "# a comment\n\n   file-token-0123456789abcdef  \n second\n"; }
  const std::string empty_file = dir + "/nv_token_empty.txt";
  { std::ofstream(empty_file) << "# only a comment\n"; }
  ::unsetenv("NERFVINS_TOKEN");

  std::vector<std::string> w;
  Result<std::string> t = ResolveBearerToken("", file, /*tls=*/true, &w);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(*t, "file-token-0123456789abcdef");
  EXPECT_TRUE(w.empty());

  w.clear();
  t = ResolveBearerToken("flag-token", "", /*tls=*/false, &w);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(*t, "flag-token");
  ASSERT_EQ(w.size(), 2u);  // visible in ps; sent over plaintext
  EXPECT_NE(w[0].find("ps"), std::string::npos);
  EXPECT_NE(w[1].find("PLAINTEXT"), std::string::npos);

  ::setenv("NERFVINS_TOKEN", "env-token", 1);
  w.clear();
  t = ResolveBearerToken("", "", /*tls=*/true, &w);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(*t, "env-token");
  EXPECT_TRUE(w.empty());
  ::unsetenv("NERFVINS_TOKEN");

  t = ResolveBearerToken("", "", /*tls=*/false, &w);
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(*t, "");

  EXPECT_EQ(ResolveBearerToken("x", file, true, nullptr).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(ResolveBearerToken("", dir + "/nv_no_such_token", true, nullptr).status().code(),
            StatusCode::kNotFound);
  Result<std::string> e = ResolveBearerToken("", empty_file, true, nullptr);
  EXPECT_EQ(e.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(e.status().message().find("holds no token"), std::string::npos);
}

TEST(Client, ConnectFailsClearly) {
  ConnectOptions co;
  co.address = "127.0.0.1:1";  // nothing listens there
  co.connect_timeout_s = 0.5;
  auto c = Client::Connect(co);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kUnavailable);
  EXPECT_NE(c.status().message().find("127.0.0.1:1"), std::string::npos);
}

TEST(Client, StreamWithQueueAndPushesFromTwoThreads) {
  Fixture f;
  const SyntheticStream s = Data(2.0);
  auto session = f.client->OpenSession(Options(s));
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  EXPECT_FALSE((*session)->info().session_id.empty());
  EXPECT_TRUE((*session)->info().lossless);
  // IMU and frames from different threads, in device order (a frame waits for its IMU).
  std::atomic<size_t> imu_sent{0};
  std::thread imu_thread([&] {
    for (const ImuSample& x : s.imu) {
      ASSERT_TRUE((*session)->PushImu(x).ok());
      ++imu_sent;
    }
  });
  for (size_t i = 0; i < s.frame_t_ns.size(); ++i) {
    // Wait until the IMU up to the frame has been pushed (PushImage flushes it ahead of the frame).
    const size_t needed = static_cast<size_t>(
        std::upper_bound(s.imu.begin(), s.imu.end(), s.frame_t_ns[i],
                         [](int64_t t, const ImuSample& x) { return t < x.t_ns; }) -
        s.imu.begin());
    while (imu_sent.load() < needed) std::this_thread::yield();
    ASSERT_TRUE((*session)
                    ->PushImage(s.frame_t_ns[i], s.image.data, s.image.cols, s.image.rows, 1,
                                i % 2 ? FrameEncoding::kPng : FrameEncoding::kMono8)
                    .ok());
  }
  imu_thread.join();
  std::vector<PoseUpdate> poses;
  while (poses.size() < s.frame_t_ns.size()) {
    auto p = (*session)->PopPose(std::chrono::milliseconds(10000));
    ASSERT_TRUE(p) << "no pose " << poses.size();
    poses.push_back(*p);
  }
  Status st = (*session)->Close("test");
  EXPECT_TRUE(st.ok()) << st.ToString();
  ASSERT_TRUE((*session)->summary());
  EXPECT_EQ((*session)->summary()->frames_processed, static_cast<int64_t>(s.frame_t_ns.size()));
  EXPECT_EQ((*session)->summary()->reason, "test");
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(poses[i].t_ns, s.frame_t_ns[i]);
    EXPECT_EQ(poses[i].tracking, TrackingState::kTracking);
    EXPECT_NEAR(poses[i].T_world_imu.p().z(), 1.2, 0.05);
    EXPECT_GT(poses[i].covariance(3, 3), 0.0);
    EXPECT_GE(poses[i].latency_ms, 0.0);
  }
  EXPECT_EQ((*session)->PushImu(s.imu[0]).code(), StatusCode::kFailedPrecondition);
}

TEST(Client, ServerErrorReachesTheCaller) {
  Fixture f;
  const SyntheticStream s = Data(1.0);
  std::atomic<int> poses{0};
  SessionCallbacks cb;
  cb.on_pose = [&](const PoseUpdate&) { ++poses; };
  auto session = f.client->OpenSession(Options(s), cb);
  ASSERT_TRUE(session.ok());
  ASSERT_TRUE((*session)->PushImu(s.imu[0]).ok());
  ASSERT_TRUE((*session)->Flush().ok());
  // A frame of the wrong size: the server ends the stream with INVALID_ARGUMENT.
  std::vector<uint8_t> small(100 * 50, 7);
  Status push =
      (*session)->PushImage(s.imu[0].t_ns, small.data(), 100, 50, 1, FrameEncoding::kMono8);
  Status st = push.ok() ? (*session)->Close() : push;
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << st.ToString();
  EXPECT_NE(st.message().find("100x50"), std::string::npos) << st.message();
  EXPECT_EQ((*session)->final_status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(poses.load(), 0);
}

TEST(Client, OpenErrorsAndRawProto) {
  Fixture f;
  const SyntheticStream s = Data(0.5);
  SessionOptions bad = Options(s);
  bad.calibration_name = "nope";
  auto r = f.client->OpenSession(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(f.client->OpenSession(SessionOptions()).status().code(), StatusCode::kInvalidArgument);

  nerfvins::v1::SessionOpen open = BuildSessionOpen(Options(s));
  EXPECT_EQ(open.client_name(), "client_test");
  EXPECT_TRUE(open.lossless());
  EXPECT_EQ(open.calibration().camera().width(), 320);
  auto raw = OpenSession(*f.client, open);
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  EXPECT_TRUE((*raw)->Close().ok());

  auto status = f.client->GetStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->max_sessions, 16);
  EXPECT_TRUE(f.client->ListMaps().ok());
  EXPECT_TRUE(f.client->ListPlugins().ok());
}

TEST(Client, CancelFreesTheServerSession) {
  Fixture f;
  const SyntheticStream s = Data(1.0);
  auto session = f.client->OpenSession(Options(s));
  ASSERT_TRUE(session.ok());
  ASSERT_EQ(f.client->GetStatus()->active_sessions, 1);
  (*session)->Cancel();
  EXPECT_EQ((*session)->final_status().code(), StatusCode::kCancelled);
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(2);
  while (f.client->GetStatus()->active_sessions != 0 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(f.client->GetStatus()->active_sessions, 0);
}

}  // namespace
}  // namespace nerfvins::client
