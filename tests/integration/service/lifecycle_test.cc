// Session lifecycle on a real server over loopback: a client that
// disconnects mid-stream is freed within 1 s; a client that reads nothing
// cannot make the server's queues grow past their bounds; GetStatus reports
// the sessions.
#include <gtest/gtest.h>

#include <atomic>

#include "tests/integration/service/service_test_util.h"

namespace nerfvins::service::testing {
namespace {

using std::chrono::milliseconds;

TEST(Lifecycle, DisconnectFreesTheSessionWithinOneSecond) {
  TestServer srv = StartTestServer(TestServerOptions());
  ASSERT_TRUE(srv.server);
  auto stub = MakeStub(srv.address);
  SyntheticStreamOptions so;
  so.duration_s = 3.0;
  const SyntheticStream data = MakeSyntheticStream(so);
  auto stream = std::make_unique<RawStream>(stub.get());
  pb::SessionOpen open = MakeOpen(data);
  open.set_lossless(true);  // every frame gives a pose (no latest-wins drops)
  ASSERT_TRUE(stream->WriteOpen(open));
  ASSERT_TRUE(stream->WaitSessionInfo(milliseconds(10000)));
  const std::vector<pb::ClientMessage> msgs = MakeDataMessages(data);
  for (size_t i = 0; i < msgs.size() / 2; ++i) ASSERT_TRUE(stream->Write(msgs[i]));
  ASSERT_TRUE(stream->WaitPoses(3, milliseconds(20000))) << GetStatus(stub.get()).DebugString();

  pb::GetStatusResponse st = GetStatus(stub.get());
  ASSERT_EQ(st.active_sessions(), 1);
  ASSERT_EQ(st.sessions_size(), 1);
  EXPECT_EQ(st.sessions(0).session_id(), stream->session_id());
  EXPECT_EQ(st.sessions(0).client_name(), "synthetic");
  EXPECT_GE(st.sessions(0).frames_processed(), 3);
  EXPECT_GT(st.sessions(0).cpu_seconds(), 0.0);
  EXPECT_GT(st.sessions(0).age_seconds(), 0.0);
  EXPECT_EQ(st.sessions_total(), 1);

  // Mid-stream: the client goes away (RST_STREAM).
  const auto t0 = std::chrono::steady_clock::now();
  stream->Cancel();
  const bool freed =
      WaitFor([&] { return GetStatus(stub.get()).active_sessions() == 0; }, milliseconds(1000));
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(freed) << "session still registered after " << dt << " s";
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);

  // The same when the whole connection is dropped.
  {
    auto stub2 = MakeStub(srv.address);
    auto s2 = std::make_unique<RawStream>(stub2.get());
    ASSERT_TRUE(s2->WriteOpen(MakeOpen(data)));
    ASSERT_TRUE(s2->WaitSessionInfo(milliseconds(10000)));
    ASSERT_EQ(GetStatus(stub.get()).active_sessions(), 1);
    s2.reset();  // cancels and tears the stream down
    stub2.reset();
    EXPECT_TRUE(
        WaitFor([&] { return GetStatus(stub.get()).active_sessions() == 0; }, milliseconds(1000)));
  }
  EXPECT_EQ(GetStatus(stub.get()).sessions_total(), 2);
}

TEST(Lifecycle, SlowClientKeepsServerQueuesBounded) {
  ServerOptions o = TestServerOptions();
  o.queues.frames = 2;
  o.queues.imu_samples = 64;
  o.queues.responses = 4;
  TestServer srv = StartTestServer(o);
  ASSERT_TRUE(srv.server);
  // The slow client: a 1 KiB receive window and no BDP window growth, and it
  // never reads, so the server's responses stall almost at once.
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto stub = pb::Localization::NewStub(
      grpc::CreateCustomChannel(srv.address, grpc::InsecureChannelCredentials(), args));
  auto status_stub = MakeStub(srv.address);
  SyntheticStreamOptions so;
  so.duration_s = 60.0;  // 600 frames, 46 MB of raw images
  const SyntheticStream data = MakeSyntheticStream(so);
  const std::vector<pb::ClientMessage> msgs = MakeDataMessages(data);

  // A client that writes as fast as it can and never reads.
  grpc::ClientContext ctx;
  auto stream = stub->Localize(&ctx);
  pb::ClientMessage open;
  *open.mutable_open() = MakeOpen(data);
  ASSERT_TRUE(stream->Write(open));
  std::atomic<size_t> written{0};
  std::thread writer([&] {
    for (const pb::ClientMessage& m : msgs) {
      if (!stream->Write(m)) return;
      ++written;
    }
  });

  int max_frames = 0, max_imu = 0;
  int64_t dropped = 0, processed = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(4);
  while (std::chrono::steady_clock::now() < end) {
    pb::GetStatusResponse st = GetStatus(status_stub.get());
    if (st.sessions_size() == 1) {
      const pb::SessionStatus& s = st.sessions(0);
      EXPECT_LE(s.frame_queue_depth(), o.queues.frames);
      EXPECT_LE(s.imu_queue_depth(), o.queues.imu_samples);
      max_frames = std::max(max_frames, s.frame_queue_depth());
      max_imu = std::max(max_imu, s.imu_queue_depth());
      dropped = s.frames_dropped();
      processed = s.frames_processed();
    }
    std::this_thread::sleep_for(milliseconds(20));
  }
  // The frame queue dropped (latest-wins) and the IMU queue filled to its
  // bound: reading paused, so the client is held back (its writes block).
  EXPECT_GT(dropped, 0);
  EXPECT_GE(max_imu, o.queues.imu_samples / 2);
  EXPECT_LT(written.load(), msgs.size()) << "the writer was never held back";
  EXPECT_LE(processed + dropped, static_cast<int64_t>(data.frame_t_ns.size()));

  ctx.TryCancel();
  writer.join();
  stream->Finish();
  EXPECT_TRUE(WaitFor([&] { return GetStatus(status_stub.get()).active_sessions() == 0; },
                      milliseconds(2000)));
}

TEST(Lifecycle, ListMapsAndPluginsAndStatus) {
  TestServer srv = StartTestServer(TestServerOptions());
  ASSERT_TRUE(srv.server);
  auto stub = MakeStub(srv.address);
  {
    grpc::ClientContext ctx;
    pb::ListMapsResponse r;
    ASSERT_TRUE(stub->ListMaps(&ctx, pb::ListMapsRequest(), &r).ok());
    EXPECT_EQ(r.maps_size(), 0);  // no maps.dir
  }
  {
    grpc::ClientContext ctx;
    pb::ListPluginsResponse r;
    ASSERT_TRUE(stub->ListPlugins(&ctx, pb::ListPluginsRequest(), &r).ok());
    for (const pb::PluginInfo& p : r.plugins()) {
      EXPECT_FALSE(p.name().empty());
      EXPECT_TRUE(p.kind() == "renderer" || p.kind() == "descriptor") << p.kind();
      EXPECT_EQ(p.abi_major(), 1u);
    }
  }
  pb::GetStatusResponse st = GetStatus(stub.get());
  EXPECT_FALSE(st.server_version().empty());
  EXPECT_EQ(st.max_sessions(), 16);
  EXPECT_GE(st.uptime_seconds(), 0.0);
}

}  // namespace
}  // namespace nerfvins::service::testing
