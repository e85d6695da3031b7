// One test per status code of the Localize stream. Each runs two sessions on
// a real server over loopback: a bystander that streams a whole sequence
// (lossless, so its pose count is exact) and a victim that receives the bad
// input. The victim's stream ends with the expected code and a precise
// message; the bystander keeps receiving poses after that and ends OK with a
// pose for every frame.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "tests/integration/service/service_test_util.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service::testing {
namespace {

using std::chrono::milliseconds;

SyntheticStream Data() {
  SyntheticStreamOptions o;
  o.duration_s = 3.0;
  return MakeSyntheticStream(o);
}

struct Expectation {
  grpc::StatusCode code;
  std::vector<std::string> needles;  ///< substrings of the message
};

/// The victim: given a fresh stream, do something bad.
using Victim = std::function<void(RawStream&, const SyntheticStream&)>;

void RunWithBystander(const ServerOptions& options, const Victim& victim, const Expectation& want,
                      const std::string& token = "", const std::string& victim_token = "") {
  TestServer srv = StartTestServer(options);
  ASSERT_TRUE(srv.server);
  const SyntheticStream data = Data();
  auto stub_a = MakeStub(srv.address);
  auto stub_b = MakeStub(srv.address);

  // Bystander: open and stream the first half.
  RawStream a(stub_a.get(), token);
  pb::SessionOpen open_a = MakeOpen(data);
  open_a.set_lossless(true);
  open_a.set_client_name("bystander");
  ASSERT_TRUE(a.WriteOpen(open_a));
  ASSERT_TRUE(a.WaitSessionInfo(milliseconds(10000))) << a.Finish().error_message();
  const std::vector<pb::ClientMessage> msgs = MakeDataMessages(data);
  const size_t half = msgs.size() / 2;
  for (size_t i = 0; i < half; ++i) ASSERT_TRUE(a.Write(msgs[i]));
  ASSERT_TRUE(a.WaitPoses(3, milliseconds(20000)));

  // Victim.
  {
    RawStream b(stub_b.get(), victim_token);
    victim(b, data);
    const grpc::Status st = b.Finish();
    EXPECT_EQ(st.error_code(), want.code) << "message: " << st.error_message();
    for (const std::string& n : want.needles)
      EXPECT_NE(st.error_message().find(n), std::string::npos)
          << "message '" << st.error_message() << "' lacks '" << n << "'";
  }

  // The bystander never noticed.
  const int poses_at_victim_end = a.poses();
  EXPECT_FALSE(a.ended());
  for (size_t i = half; i < msgs.size(); ++i) ASSERT_TRUE(a.Write(msgs[i]));
  pb::ClientMessage end;
  end.mutable_end()->set_reason("bystander done");
  ASSERT_TRUE(a.Write(end));
  a.WritesDone();
  const grpc::Status sa = a.Finish();
  EXPECT_TRUE(sa.ok()) << sa.error_message();
  EXPECT_EQ(a.poses(), static_cast<int>(data.frame_t_ns.size()));
  EXPECT_GT(a.poses(), poses_at_victim_end);
  const auto m = a.messages();
  ASSERT_FALSE(m.empty());
  EXPECT_TRUE(m.back().has_ended());
}

/// Opens the victim's session and waits until it is ready.
void OpenOk(RawStream& b, const SyntheticStream& data) {
  ASSERT_TRUE(b.WriteOpen(MakeOpen(data)));
  ASSERT_TRUE(b.WaitSessionInfo(milliseconds(10000)));
}

/// Sends the victim's data up to (not including) the k-th frame.
void SendUntilFrame(RawStream& b, const SyntheticStream& data, int k) {
  int frames = 0;
  for (const pb::ClientMessage& m : MakeDataMessages(data)) {
    if (m.has_frame() && frames++ == k) return;
    b.Write(m);
  }
}

// ---- INVALID_ARGUMENT -----------------------------------------------------------

TEST(StatusCodes, InvalidArgumentNanImu) {
  RunWithBystander(
      TestServerOptions(),
      [](RawStream& b, const SyntheticStream& data) {
        OpenOk(b, data);
        pb::ClientMessage m;
        ToProto(data.imu[0], m.mutable_imu()->add_samples());
        ToProto(data.imu[1], m.mutable_imu()->add_samples());
        m.mutable_imu()->mutable_samples(1)->mutable_accel()->set_x(
            std::numeric_limits<double>::infinity());
        b.Write(m);
      },
      {grpc::StatusCode::INVALID_ARGUMENT, {"imu.samples[1].accel.x must be finite", "inf"}});
}

TEST(StatusCodes, InvalidArgumentBadEncoding) {
  RunWithBystander(TestServerOptions(),
                   [](RawStream& b, const SyntheticStream& data) {
                     OpenOk(b, data);
                     SendUntilFrame(b, data, 2);
                     pb::ClientMessage m;
                     *m.mutable_frame() = MakeFrame(data, 2, pb::Frame::JPEG);
                     m.mutable_frame()->set_data("\xff\xd8 definitely not a jpeg");
                     b.Write(m);
                   },
                   {grpc::StatusCode::INVALID_ARGUMENT, {"cannot decode the JPEG"}});
}

TEST(StatusCodes, InvalidArgumentWrongImageSize) {
  RunWithBystander(
      TestServerOptions(),
      [](RawStream& b, const SyntheticStream& data) {
        OpenOk(b, data);
        SendUntilFrame(b, data, 1);
        pb::ClientMessage m;
        *m.mutable_frame() = MakeFrame(data, 1, pb::Frame::MONO8);
        m.mutable_frame()->set_height(120);
        m.mutable_frame()->mutable_data()->resize(320 * 120);
        b.Write(m);
      },
      {grpc::StatusCode::INVALID_ARGUMENT, {"image is 320x120", "calibration says 320x240"}});
}

TEST(StatusCodes, InvalidArgumentFirstMessageNotOpen) {
  RunWithBystander(
      TestServerOptions(),
      [](RawStream& b, const SyntheticStream& data) {
        pb::ClientMessage m;
        ToProto(data.imu[0], m.mutable_imu()->add_samples());
        b.Write(m);
      },
      {grpc::StatusCode::INVALID_ARGUMENT, {"first message", "must be a SessionOpen, got imu"}});
}

TEST(StatusCodes, InvalidArgumentBadCalibration) {
  RunWithBystander(TestServerOptions(),
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MakeOpen(data);
                     open.mutable_calibration()->mutable_camera()->set_fx(
                         std::numeric_limits<double>::quiet_NaN());
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::INVALID_ARGUMENT, {"open.calibration.camera", "fx"}});
}

// Issue 17, finding 1: these overrides overflowed the tracker's cell count to 0
// and the first frame killed the whole server with SIGFPE.
TEST(StatusCodes, InvalidArgumentHostileTrackerGridOverrides) {
  RunWithBystander(
      TestServerOptions(),
      [](RawStream& b, const SyntheticStream& data) {
        pb::SessionOpen open = MakeOpen(data);
        open.set_estimator_overrides_yaml("tracker: {grid_cols: 65536, grid_rows: 65536}");
        if (!b.WriteOpen(open)) return;
        // Should the open pass, its frames would reach the tracker.
        for (const pb::ClientMessage& m : MakeDataMessages(data)) {
          if (!b.Write(m)) break;
        }
      },
      {grpc::StatusCode::INVALID_ARGUMENT, {"tracker.grid_cols", "65536"}});
}

// ---- FAILED_PRECONDITION --------------------------------------------------------

TEST(StatusCodes, FailedPreconditionFrameBeforeReady) {
  RunWithBystander(TestServerOptions(),
                   [](RawStream& b, const SyntheticStream& data) {
                     OpenOk(b, data);
                     pb::ClientMessage m;
                     *m.mutable_frame() = MakeFrame(data, 0);
                     b.Write(m);
                   },
                   {grpc::StatusCode::FAILED_PRECONDITION, {"before any IMU sample", "not ready"}});
}

TEST(StatusCodes, FailedPreconditionNonMonotonicStamps) {
  RunWithBystander(
      TestServerOptions(),
      [](RawStream& b, const SyntheticStream& data) {
        OpenOk(b, data);
        pb::ClientMessage m1, m2;
        ToProto(data.imu[5], m1.mutable_imu()->add_samples());
        ToProto(data.imu[4], m2.mutable_imu()->add_samples());
        b.Write(m1);
        b.Write(m2);
      },
      {grpc::StatusCode::FAILED_PRECONDITION,
       {"imu stamp " + std::to_string(Data().imu[4].t_ns) + " ns",
        "before the previous imu stamp " + std::to_string(Data().imu[5].t_ns) + " ns"}});
}

// ---- NOT_FOUND ----------------------------------------------------------------------

TEST(StatusCodes, NotFoundUnknownMap) {
  const std::string maps = nerfvins::testkit::MakeTempDir("maps_empty");
  ServerOptions o = TestServerOptions();
  o.maps.dir = maps;
  RunWithBystander(o,
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MakeOpen(data);
                     open.set_map_id("atlantis");
                     ToProto(Sim3d(), open.mutable_t_map_world());
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::NOT_FOUND, {"unknown map 'atlantis'"}});
}

TEST(StatusCodes, NotFoundUnknownCalibrationName) {
  RunWithBystander(TestServerOptions(),
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MakeOpen(data);
                     open.set_calibration_name("d999");
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::NOT_FOUND, {"unknown calibration name 'd999'"}});
}

TEST(StatusCodes, NotFoundUnknownPreset) {
  const std::string presets = nerfvins::testkit::MakeTempDir("presets");
  std::ofstream(presets + "/small.yaml") << "tracker: {num_features: 80}\n";
  ServerOptions o = TestServerOptions();
  o.estimator.presets_dir = presets;
  RunWithBystander(o,
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MakeOpen(data);
                     open.set_preset("turbo");
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::NOT_FOUND, {"unknown estimator preset 'turbo'"}});
}

// Issue 17: the presets on offer are listed to authenticated callers only,
// and never with the server's paths.
TEST(StatusCodes, NotFoundUnknownPresetListsPresetsOnlyWithAuth) {
  const std::string presets = nerfvins::testkit::MakeTempDir("presets_auth");
  std::ofstream(presets + "/small.yaml") << "tracker: {num_features: 80}\n";
  ServerOptions o = TestServerOptions();
  o.estimator.presets_dir = presets;
  o.auth.tokens = {"0123456789abcdef-token"};
  RunWithBystander(
      o,
      [](RawStream& b, const SyntheticStream& data) {
        pb::SessionOpen open = MakeOpen(data);
        open.set_preset("turbo");
        b.WriteOpen(open);
      },
      {grpc::StatusCode::NOT_FOUND, {"unknown estimator preset 'turbo'", "small"}},
      "0123456789abcdef-token", "0123456789abcdef-token");
}

TEST(StatusCodes, NotFoundUnknownPlugin) {
  const std::string maps = nerfvins::testkit::MakeTempDir("maps_plugin");
  std::filesystem::create_directories(maps + "/room");
  std::ofstream(maps + "/room/map.yaml")
      << "format: nerfvins-map\nversion: 1\nname: room\nrenderer: {name: no_such_renderer, "
         "version: \"1.0\"}\n";
  ServerOptions o = TestServerOptions();
  o.maps.dir = maps;
  RunWithBystander(o,
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MakeOpen(data);
                     open.set_map_id("room");
                     ToProto(Sim3d(), open.mutable_t_map_world());
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::NOT_FOUND, {"map 'room'", "no_such_renderer"}});
}

// ---- map sessions (plugins/testing: renderer "stub", descriptor "testgrid") -----------

/// A maps folder with one map "room" (map.yaml) and one named by its folder.
std::string MakeMaps(const std::string& renderer) {
  const std::string maps = nerfvins::testkit::MakeTempDir("maps");
  std::filesystem::create_directories(maps + "/room");
  std::ofstream(maps + "/room/map.yaml")
      << "format: nerfvins-map\nversion: 1\nname: room\nrenderer: {name: " << renderer
      << ", version: \"1.0.0\"}\nkeyframes: {count: 12}\n";
  std::filesystem::create_directories(maps + "/hall_folder");
  std::ofstream(maps + "/hall_folder/map.yaml")
      << "format: nerfvins-map\nrenderer: {name: " << renderer << "}\n";
  return maps;
}

bool TestPluginsBuilt() {
  return std::filesystem::exists(nerfvins::testkit::PluginDir() +
                                 "/libnerfvins_renderer_stub.so") &&
         std::filesystem::exists(nerfvins::testkit::PluginDir() +
                                 "/libnerfvins_descriptor_testgrid.so");
}

pb::SessionOpen MapOpen(const SyntheticStream& data, const std::string& map_id) {
  pb::SessionOpen open = MakeOpen(data);
  open.set_map_id(map_id);
  ToProto(Sim3d(2.0, Quat::Identity(), Vec3(1, 2, 3)), open.mutable_t_map_world());
  return open;
}

TEST(StatusCodes, MapSessionFindsTheMapAndPluginsAndStreamsMapPoses) {
  if (!TestPluginsBuilt())
    GTEST_SKIP() << "SKIPPED: plugins/testing not built (target nerfvins_testing_plugins)";
  ServerOptions o = TestServerOptions();
  o.maps.dir = MakeMaps("stub");
  o.plugins.default_descriptor = "testgrid";
  TestServer srv = StartTestServer(o);
  ASSERT_TRUE(srv.server);
  auto stub = MakeStub(srv.address);
  {
    grpc::ClientContext ctx;
    pb::ListMapsResponse r;
    ASSERT_TRUE(stub->ListMaps(&ctx, pb::ListMapsRequest(), &r).ok());
    ASSERT_EQ(r.maps_size(), 2);
    EXPECT_EQ(r.maps(0).id(), "hall_folder");  // no `name`: the folder name
    EXPECT_EQ(r.maps(1).id(), "room");
    EXPECT_EQ(r.maps(1).renderer_plugin(), "stub");
    EXPECT_EQ(r.maps(1).descriptor_plugin(), "testgrid");
    EXPECT_EQ(r.maps(1).num_keyframes(), 12);
  }
  // The map session runs the estimator with the map updater (the stub's
  // renders need not match anything: the VIO goes on) and reports every pose
  // in the map frame too: T_map_imu = T_map_world * T_world_imu.
  const SyntheticStream data = Data();
  RawStream s(stub.get());
  pb::SessionOpen open = MapOpen(data, "room");
  open.set_lossless(true);
  SendAll(s, data, open);
  const grpc::Status st = s.Finish();
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_EQ(s.poses(), static_cast<int>(data.frame_t_ns.size()));
  int checked = 0;
  for (const pb::ServerMessage& m : s.messages()) {
    if (!m.has_pose() || !m.pose().has_t_map_imu()) continue;
    const pb::Pose& w = m.pose().t_world_imu();
    const pb::Pose& mp = m.pose().t_map_imu();
    // Sim3(2, I, (1, 2, 3)): p_map = 2 p_world + (1, 2, 3).
    EXPECT_NEAR(mp.position().x(), 2 * w.position().x() + 1, 1e-9);
    EXPECT_NEAR(mp.position().y(), 2 * w.position().y() + 2, 1e-9);
    EXPECT_NEAR(mp.position().z(), 2 * w.position().z() + 3, 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 0) << "no pose carried T_map_imu";
}

TEST(StatusCodes, NotFoundUnknownDescriptorPlugin) {
  if (!TestPluginsBuilt())
    GTEST_SKIP() << "SKIPPED: plugins/testing not built (target nerfvins_testing_plugins)";
  ServerOptions o = TestServerOptions();
  o.maps.dir = MakeMaps("stub");
  o.plugins.default_descriptor = "testgrid";
  o.plugins.allow_client_choice = true;
  RunWithBystander(o,
                   [](RawStream& b, const SyntheticStream& data) {
                     pb::SessionOpen open = MapOpen(data, "room");
                     open.mutable_plugins()->set_descriptor_plugin("no_such_descriptor");
                     b.WriteOpen(open);
                   },
                   {grpc::StatusCode::NOT_FOUND, {"no_such_descriptor"}});
}

TEST(StatusCodes, PluginErrorKeepsItsCode) {
  if (!std::filesystem::exists(nerfvins::testkit::PluginDir() +
                               "/libnerfvins_renderer_failcreate.so"))
    GTEST_SKIP() << "SKIPPED: plugins/testing not built (target nerfvins_testing_plugins)";
  ServerOptions o = TestServerOptions();
  o.maps.dir = MakeMaps("failcreate");
  RunWithBystander(
      o, [](RawStream& b, const SyntheticStream& data) { b.WriteOpen(MapOpen(data, "room")); },
      {grpc::StatusCode::RESOURCE_EXHAUSTED, {"map 'room'", "cannot reserve 12 GiB"}});
}

// ---- RESOURCE_EXHAUSTED ------------------------------------------------------------

TEST(StatusCodes, ResourceExhaustedSessionCap) {
  ServerOptions o = TestServerOptions();
  o.max_sessions = 2;
  TestServer srv = StartTestServer(o);
  ASSERT_TRUE(srv.server);
  const SyntheticStream data = Data();
  auto stub = MakeStub(srv.address);
  RawStream a(stub.get()), b(stub.get());
  pb::SessionOpen open = MakeOpen(data);
  open.set_lossless(true);
  ASSERT_TRUE(a.WriteOpen(open));
  ASSERT_TRUE(b.WriteOpen(open));
  ASSERT_TRUE(a.WaitSessionInfo(milliseconds(10000)));
  ASSERT_TRUE(b.WaitSessionInfo(milliseconds(10000)));
  {
    RawStream c(stub.get());
    c.WriteOpen(open);
    const grpc::Status st = c.Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
    EXPECT_NE(st.error_message().find("session cap reached: 2 of 2"), std::string::npos)
        << st.error_message();
  }
  // Both admitted sessions run to the end.
  for (RawStream* s : {&a, &b}) {
    for (const pb::ClientMessage& m : MakeDataMessages(data)) ASSERT_TRUE(s->Write(m));
    pb::ClientMessage end;
    end.mutable_end();
    s->Write(end);
    s->WritesDone();
  }
  EXPECT_TRUE(a.Finish().ok());
  EXPECT_TRUE(b.Finish().ok());
  EXPECT_EQ(a.poses(), static_cast<int>(data.frame_t_ns.size()));
  EXPECT_EQ(b.poses(), static_cast<int>(data.frame_t_ns.size()));
  // Once they are gone a new session is admitted again.
  ASSERT_TRUE(
      WaitFor([&] { return GetStatus(stub.get()).active_sessions() == 0; }, milliseconds(5000)));
  RawStream d(stub.get());
  d.WriteOpen(open);
  EXPECT_TRUE(d.WaitSessionInfo(milliseconds(10000)));
}

// ---- UNAUTHENTICATED ----------------------------------------------------------------

TEST(StatusCodes, UnauthenticatedWithoutToken) {
  ServerOptions o = TestServerOptions();
  o.auth.tokens = {"good-token-0123456789"};
  RunWithBystander(
      o, [](RawStream& b, const SyntheticStream& data) { b.WriteOpen(MakeOpen(data)); },
      {grpc::StatusCode::UNAUTHENTICATED, {"missing 'authorization: Bearer <token>'"}},
      "good-token-0123456789");
}

TEST(StatusCodes, UnauthenticatedWrongToken) {
  ServerOptions o = TestServerOptions();
  o.auth.tokens = {"good-token-0123456789"};
  RunWithBystander(
      o, [](RawStream& b, const SyntheticStream& data) { b.WriteOpen(MakeOpen(data)); },
      {grpc::StatusCode::UNAUTHENTICATED, {"invalid bearer token"}}, "good-token-0123456789",
      "bad-token-0123456789");
}

}  // namespace
}  // namespace nerfvins::service::testing
