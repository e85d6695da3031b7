// Issue 17: "one client must never crash the server, lock it or starve it".
// Every probe of the findings, run as a hostile client would, against
// the real nerfvins-server binary on loopback (real gRPC), each with a
// normal session on the side that must still get every one of its poses.
// The last test runs the probes together and checks the server's peak RSS.
//
// See security_util.h for running the probes against another server binary
// (NV_SECURITY_SERVER_EXE, NV_SECURITY_LEGACY_CONFIG=1).
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "nv_test_health.grpc.pb.h"
#include "nv_test_reflection.grpc.pb.h"
#include "tests/security/security_util.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::security {
namespace {

using service::testing::MakeDataMessages;
using service::testing::MakeFrame;
using service::testing::MakeOpen;
using service::testing::MakeSelfSignedCert;
using service::testing::ReadFileText;
using service::testing::RunCommand;
using service::testing::WaitFor;
using std::chrono::milliseconds;
namespace fs = std::filesystem;

const char* Code(const grpc::Status& s) {
  switch (s.error_code()) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    default:
      return "other";
  }
}

#define EXPECT_CODE(status, code)                                \
  EXPECT_EQ((status).error_code(), grpc::StatusCode::code)       \
      << "got " << Code(status) << " (" << (status).error_code() \
      << "): " << (status).error_message()

std::string Dir(const std::string& tag) { return testkit::MakeTempDir("security_" + tag); }

pb::GetStatusResponse Status(const std::string& address, const std::string& token = "") {
  auto stub = Stub(address);
  grpc::ClientContext ctx;
  if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  pb::GetStatusResponse r;
  stub->GetStatus(&ctx, pb::GetStatusRequest(), &r);
  return r;
}

// ---- finding 1: estimator overrides --------------------------------------------

TEST(Security, F1_HostileOverridesAreRefusedNamingKeyAndRange) {
  const std::string dir = Dir("f1");
  // The default policy: a short list of safe keys.
  ServerProcess srv(dir, BaseConfig());
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"tracker: {grid_cols: 65536, grid_rows: 65536}", "tracker.grid_cols"},
      {"slam: {max_features: 100000000}", "slam.max_features"},
      {"initializer: {window_s: 1e9}", "initializer.window_s"},
      {"msckf: {triangulation: {max_iterations: 2147483647}}", "msckf.triangulation"},
      {"propagator: {max_imu_extrapolation_s: 1e300}", "propagator.max_imu_extrapolation_s"},
      {"state: {max_clones: 60}", "state.max_clones"},
      {"tracker: {num_features: 1e300}", "tracker.num_features"},
  };
  for (const auto& [yaml, key] : refused) {
    pb::SessionOpen open = MakeOpen(SmallStream());
    open.set_estimator_overrides_yaml(yaml);
    const grpc::Status st = OpenAndFinish(srv.address(), open);
    EXPECT_CODE(st, INVALID_ARGUMENT) << yaml;
    EXPECT_NE(st.error_message().find(key), std::string::npos) << st.error_message();
  }
  EXPECT_TRUE(srv.Alive()) << srv.Log();
  EXPECT_EQ(side.Finish(), "");
}

TEST(Security, F1_EveryKeyAllowedStillHasARange) {
  const std::string dir = Dir("f1b");
  ServerProcess srv(dir, BaseConfig("client_overrides: {allowed_keys: [\"*\"]}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"tracker: {grid_cols: 65536, grid_rows: 65536}", "tracker.grid_cols must be in [1, 256]"},
      {"slam: {max_features: 100000000}", "slam.max_features must be in [0, 300]"},
      {"initializer: {window_s: 1e9}", "initializer.window_s must be in (0, 10]"},
      {"msckf: {triangulation: {max_iterations: 2147483647}}",
       "msckf.triangulation.max_iterations must be in [0, 100]"},
      {"propagator: {max_imu_extrapolation_s: 1e300}",
       "propagator.max_imu_extrapolation_s must be in [0, 1]"},
  };
  for (const auto& [yaml, needle] : refused) {
    pb::SessionOpen open = MakeOpen(SmallStream());
    open.set_estimator_overrides_yaml(yaml);
    const grpc::Status st = OpenAndFinish(srv.address(), open);
    EXPECT_CODE(st, INVALID_ARGUMENT) << yaml;
    EXPECT_NE(st.error_message().find(needle), std::string::npos) << st.error_message();
  }
  EXPECT_TRUE(srv.Alive()) << srv.Log();
  EXPECT_EQ(side.Finish(), "");
}

// ---- finding 2: image decompression bomb ----------------------------------------

TEST(Security, F2_PngBombIsRefusedFromItsHeader) {
  const std::string dir = Dir("f2");
  ServerProcess srv(dir, BaseConfig());
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const std::string bomb = PngBomb(16384, 16);  // 2 x 16384^2 bytes when decoded
  std::printf("PNG bomb: %zu bytes, decodes to %.2f GiB\n", bomb.size(),
              2.0 * 16384 * 16384 / (1 << 30));
  pb::Frame f = MakeFrame(SmallStream(), 0, pb::Frame::PNG);
  f.set_data(bomb);
  const double cpu0 = srv.CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  const grpc::Status st = SendFrameAfterImu(srv.address(), f);
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_CODE(st, INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("16384x16384"), std::string::npos) << st.error_message();
  const long peak_kb = srv.PeakRssKb();
  std::printf("bomb refused in %.2f s (server CPU %.2f s); server peak RSS %.1f MiB\n", dt,
              srv.CpuSeconds() - cpu0, peak_kb / 1024.0);
  EXPECT_LT(peak_kb, 512 * 1024) << "the bomb was decoded";
  EXPECT_TRUE(srv.Alive());
  EXPECT_EQ(side.Finish(), "");
}

// ---- finding 3: the session cap held forever -----------------------------------------

TEST(Security, F3_SilentStreamsLoseTheirSlots) {
  const std::string dir = Dir("f3");
  ServerProcess srv(dir, BaseConfig("max_sessions: 6\n"
                                    "limits: {open_timeout_s: 1, max_sessions_per_peer: 5, "
                                    "not_serving_when_full: true}\n",
                                    "max_sessions: 6\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  ASSERT_TRUE(
      WaitFor([&] { return Status(srv.address()).active_sessions() == 1; }, milliseconds(5000)));
  // Silent streams on one connection, as many as the server takes from us.
  auto channel = Channel(srv.address());
  auto stub = pb::Localization::NewStub(channel);
  std::vector<std::unique_ptr<Probe>> silent;
  for (int i = 0; i < 4; ++i) silent.push_back(std::make_unique<Probe>(stub.get()));
  // Streams are admitted asynchronously: until the server holds all four, an
  // extra stream could take one of their places (seen under TSan: the extra
  // one was admitted and ended INVALID_ARGUMENT when it closed unopened).
  ASSERT_TRUE(
      WaitFor([&] { return Status(srv.address()).active_sessions() == 5; }, milliseconds(900)))
      << "the four silent streams were not all admitted before their 1 s open deadline";
  // With the side session that is 5 from 127.0.0.1: the next one is refused
  // at once (limits.max_sessions_per_peer).
  {
    Probe extra(stub.get());
    const grpc::Status st = extra.Finish(milliseconds(3000));
    EXPECT_CODE(st, RESOURCE_EXHAUSTED);
  }
  const auto t0 = std::chrono::steady_clock::now();
  for (auto& p : silent) {
    p->WaitEnded(milliseconds(8000));  // silent: our side stays open
    const grpc::Status st = p->Finish(milliseconds(1000));
    EXPECT_CODE(st, DEADLINE_EXCEEDED);
    EXPECT_NE(st.error_message().find("no SessionOpen within 1 s"), std::string::npos)
        << st.error_message();
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("4 silent streams ended after %.2f s\n", dt);
  EXPECT_LT(dt, 4.0);
  // Their slots are free: a normal session is admitted.
  ASSERT_TRUE(
      WaitFor([&] { return Status(srv.address()).active_sessions() == 1; }, milliseconds(3000)));
  {
    auto stub2 = Stub(srv.address());
    Probe p(stub2.get());
    p.Open(MakeOpen(SmallStream()));
    EXPECT_TRUE(p.WaitSessionInfo(milliseconds(10000)));
  }
  EXPECT_EQ(side.Finish(), "");
}

TEST(Security, F3_HealthSaysNotServingWhileFull) {
  const std::string dir = Dir("f3h");
  ServerProcess srv(dir, BaseConfig("max_sessions: 2\nlimits: {not_serving_when_full: true}\n",
                                    "max_sessions: 2\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  auto health = grpc::health::v1::Health::NewStub(Channel(srv.address()));
  auto check = [&] {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    grpc::health::v1::HealthCheckRequest req;
    grpc::health::v1::HealthCheckResponse resp;
    health->Check(&ctx, req, &resp);
    return resp.status();
  };
  EXPECT_EQ(check(), grpc::health::v1::HealthCheckResponse::SERVING);
  auto stub = Stub(srv.address());
  {
    Probe a(stub.get()), b(stub.get());
    a.Open(MakeOpen(SmallStream()));
    b.Open(MakeOpen(SmallStream()));
    ASSERT_TRUE(a.WaitSessionInfo(milliseconds(10000)));
    ASSERT_TRUE(b.WaitSessionInfo(milliseconds(10000)));
    EXPECT_TRUE(
        WaitFor([&] { return check() == grpc::health::v1::HealthCheckResponse::NOT_SERVING; },
                milliseconds(3000)));
  }
  EXPECT_TRUE(WaitFor([&] { return check() == grpc::health::v1::HealthCheckResponse::SERVING; },
                      milliseconds(5000)));
}

TEST(Security, F3_IdleSessionsEnd) {
  const std::string dir = Dir("f3i");
  ServerProcess srv(dir, BaseConfig("limits: {idle_timeout_s: 1.5}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  auto stub = Stub(srv.address());
  Probe p(stub.get());
  p.Open(MakeOpen(SmallStream()));
  ASSERT_TRUE(p.WaitSessionInfo(milliseconds(10000)));
  ASSERT_TRUE(WaitFor([&] { return p.ended(); }, milliseconds(8000)));
  const grpc::Status st = p.Finish();
  EXPECT_CODE(st, DEADLINE_EXCEEDED);
  EXPECT_NE(st.error_message().find("idle"), std::string::npos) << st.error_message();
}

// ---- finding 4: a client that never reads ------------------------------------------------

// Writes frames 1 ns apart after one IMU sample, as fast as the server
// takes them, for at most `seconds`, and never reads. Returns how it ended.
/// Opens a stream and writes frames for `seconds` without ever reading.
/// *server_ended (optional): a write failed before that deadline, i.e. the
/// server ended the stream (the client then does not cancel it).
grpc::Status NeverRead(const std::string& address, double seconds, int* frames_written,
                       const std::string& token = "", bool* server_ended_out = nullptr) {
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  auto stub = pb::Localization::NewStub(Channel(address, args));
  grpc::ClientContext ctx;
  if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
  auto stream = stub->Localize(&ctx);
  const service::testing::SyntheticStream& s = SmallStream();
  pb::ClientMessage open;
  *open.mutable_open() = MakeOpen(s);
  stream->Write(open);
  pb::ClientMessage imu;
  for (int i = 0; i < 8; ++i)
    service::ToProto(s.imu[static_cast<size_t>(i)], imu.mutable_imu()->add_samples());
  stream->Write(imu);
  pb::ClientMessage frame;
  *frame.mutable_frame() = MakeFrame(s, 0);
  const int64_t t_base = s.imu[7].t_ns - 5'000'000;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  // A write blocks while the server does not read, and so may Finish: a
  // watchdog cancels the call 10 s after the client's own deadline.
  std::atomic<bool> finished{false};
  std::thread guard([&] {
    if (!WaitFor([&] { return finished.load(); },
                 std::chrono::milliseconds(static_cast<int>(seconds * 1000) + 10000)))
      ctx.TryCancel();
  });
  int n = 0;
  bool server_ended = false;
  grpc::WriteOptions wo;
  while (std::chrono::steady_clock::now() < end) {
    frame.mutable_frame()->set_t_ns(t_base + n);
    if (!stream->Write(frame, wo)) {
      server_ended = true;  // the stream is over: its status is the server's
      break;
    }
    ++n;
  }
  *frames_written = n;
  // At the client's deadline it cancels (CANCELLED); after a failed write the
  // status read below is the one the server ended the stream with.
  if (!server_ended) ctx.TryCancel();
  pb::ServerMessage m;
  while (stream->Read(&m)) {
  }
  const grpc::Status st = stream->Finish();
  finished = true;
  guard.join();
  if (server_ended_out) *server_ended_out = server_ended;
  return st;
}

TEST(Security, F4_ANonReaderEndsAndMemoryStaysFlat) {
  const std::string dir = Dir("f4");
  ServerProcess srv(dir, BaseConfig("queues: {responses: 8}\n"
                                    "limits: {slow_reader: end, slow_reader_timeout_s: 2}\n",
                                    "queues: {responses: 8}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const long rss0 = srv.RssKb();
  const double cpu0 = srv.CpuSeconds();
  const auto t0 = std::chrono::steady_clock::now();
  int written = 0;
  // The server ends the stream, then releases the session's slot (GetStatus).
  // The two are asynchronous (under TSan in CI the stream had ended before
  // GetStatus showed the slot free), so each is checked on its own. The status
  // cannot reach a client that reads nothing (it queues behind the unread
  // poses), so the server cancels the call: the client sees CANCELLED before
  // its own deadline, and the server's log names the reason.
  bool server_ended = false;
  const grpc::Status st = NeverRead(srv.address(), 6.0, &written, "", &server_ended);
  const int ended_at_ms = static_cast<int>(
      std::chrono::duration_cast<milliseconds>(std::chrono::steady_clock::now() - t0).count());
  const long rss1 = srv.RssKb();  // at the stream's end, as before the checks below
  EXPECT_TRUE(server_ended) << "the client reached its own 6 s deadline: " << st.error_message();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::CANCELLED) << st.error_message();
  EXPECT_TRUE(
      WaitFor([&] { return srv.Log().find("limits.slow_reader = end") != std::string::npos; },
              milliseconds(5000)))
      << srv.Log();
  EXPECT_TRUE(
      WaitFor([&] { return Status(srv.address()).active_sessions() <= 1; }, milliseconds(5000)))
      << "the non-reader's stream ended but its session still holds a slot";
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = srv.CpuSeconds() - cpu0;
  std::printf(
      "non-reader: %d frames written in %.1f s; its session ended after %d ms; server RSS "
      "%.1f -> %.1f MiB, CPU %.2f s (%.0f %% of a core)\n",
      written, wall, ended_at_ms, rss0 / 1024.0, rss1 / 1024.0, cpu, 100 * cpu / wall);
  // slow_reader_timeout_s is 2 s.
  EXPECT_LT(ended_at_ms, 5000) << "the non-reader's stream was not ended by the server in time";
  if (kSanitizedBuild)
    std::printf("sanitized build: the RSS bound (64 MiB) is checked by the Release suite\n");
  else
    EXPECT_LT(rss1 - rss0, 64 * 1024) << "memory grew while the client did not read";
  EXPECT_EQ(side.Finish(), "");
}

TEST(Security, F4_DropOldestKeepsMemoryFlat) {
  const std::string dir = Dir("f4d");
  ServerProcess srv(dir, BaseConfig("queues: {responses: 8}\nlimits: {slow_reader: drop_oldest}\n",
                                    "queues: {responses: 8}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const long rss0 = srv.RssKb();
  int written = 0;
  // RSS once a second while the client writes as fast as it can and reads
  // nothing: after a warm-up (allocator arenas, HTTP/2 buffers) it must stop
  // growing. Two things make a plain "late minus early" test flaky:
  //  - gRPC's buffers make single samples swing by +-20 MiB on a loaded
  //    machine, so windows are compared by their medians;
  //  - the server's RSS can rise once by ~55 MiB well after the warm-up (a
  //    new allocator arena or a grown HTTP/2 window; seen at t = 9 s in a
  //    clean-clone CI run: 80 .. 86 then 148 165 153 .. 132 MiB) and then stay
  //    flat. That is bounded memory, not a leak.
  // A leak grows steadily, so it raises the median of each window over the one
  // before it; a one-off step raises only one of them. The last three quarters
  // of the run are cut into three windows W1 W2 W3 and the check is
  //   min(med(W2) - med(W1), med(W3) - med(W2)) < tolerance,
  // with the absolute peak bounded separately. The windows' centres are 6 s
  // apart, so a 16 MiB tolerance catches a leak of 2.7 MiB/s (about 110 bytes
  // per dropped frame at the ~25k frames/s this writes).
  std::vector<long> rss;
  std::atomic<bool> sampling{true};
  std::thread sampler([&] {
    while (sampling) {
      std::this_thread::sleep_for(milliseconds(1000));
      rss.push_back(srv.RssKb());
    }
  });
  const double seconds = 24.0;
  NeverRead(srv.address(), seconds, &written);
  sampling = false;
  sampler.join();
  std::string trace;
  for (long r : rss) trace += std::to_string(r / 1024) + " ";
  std::printf("drop_oldest non-reader: %d frames in %.0f s; RSS %.1f MiB at start, then (MiB) %s\n",
              written, seconds, rss0 / 1024.0, trace.c_str());
  ASSERT_GE(rss.size(), 20u);
  auto median = [&](size_t begin, size_t end) {
    std::vector<long> w(rss.begin() + begin, rss.begin() + end);
    std::sort(w.begin(), w.end());
    return w.size() % 2 ? w[w.size() / 2] : (w[w.size() / 2 - 1] + w[w.size() / 2]) / 2;
  };
  const size_t n = rss.size();
  const long w1 = median(n / 4, n / 2), w2 = median(n / 2, 3 * n / 4), w3 = median(3 * n / 4, n);
  // The peak: bounded, well under the 1 GiB for all probes together.
  // 256 MiB, not less: on the loaded 2-core VM the Release server's RSS
  // climbs in steps to a plateau while it reads ~20k frames/s from a client
  // that never reads (gRPC's HTTP/2 buffers and glibc's per-thread arenas):
  // peaks of +124 and +127 MiB over the start were measured in passing runs
  // (+143 MiB with MALLOC_ARENA_MAX=4), so the 128 MiB bound this test had
  // was a coin toss. A leak is the flatness check's job below.
  if (kSanitizedBuild)
    std::printf("sanitized build: the RSS bound (256 MiB) is checked by the Release suite\n");
  else
    EXPECT_LT(*std::max_element(rss.begin(), rss.end()) - rss0, 256 * 1024)
        << "samples (MiB) " << trace;
  // Under a sanitizer the allocator's recycling of its quarantine and caches
  // creeps by up to ~15 MiB over such a run (measured under ASan: medians
  // 458 -> 471 MiB), so the tolerance there is 48 MiB; Release keeps 16.
  const long tolerance_kb = (kSanitizedBuild ? 48 : 16) * 1024;
  EXPECT_LT(std::min(w2 - w1, w3 - w2), tolerance_kb)
      << "memory kept growing: window medians " << w1 / 1024 << " -> " << w2 / 1024 << " -> "
      << w3 / 1024 << " MiB; samples (MiB) " << trace;
  EXPECT_EQ(side.Finish(), "");
}

// ---- finding 5: secure deployment ----------------------------------------------------------

TEST(Security, F5_ConfigRefusesWeakTokensAndSilentPlaintext) {
  const std::string dir = Dir("f5");
  std::string out;
  std::ofstream(dir + "/short.yaml") << BaseConfig() << "auth: {tokens: [\"x\"]}\n";
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", dir + "/short.yaml", "--check-config"}, &out), 2)
      << out;
  EXPECT_NE(out.find("auth.min_token_length"), std::string::npos) << out;
  std::ofstream(dir + "/open.yaml") << BaseConfig() << "listen: \"0.0.0.0:0\"\n";
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", dir + "/open.yaml", "--check-config"}, &out), 2)
      << out;
  EXPECT_NE(out.find("insecure: true"), std::string::npos) << out;
  // With `insecure: true` it starts, and says loudly that it is plaintext.
  ServerProcess srv(dir,
                    BaseConfig("insecure: true\nauth: {tokens: [\"0123456789abcdef0123\"]}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  EXPECT_TRUE(WaitFor([&] { return srv.Log().find("*** PLAINTEXT") != std::string::npos; },
                      milliseconds(3000)))
      << srv.Log();
  EXPECT_NE(srv.Log().find("bearer tokens are accepted over plaintext"), std::string::npos);
  // The client warns when it sends a token without TLS, and reads it from a file.
  std::ofstream(dir + "/token.txt") << "# a comment\n0123456789abcdef0123\n";
  RunCommand(testkit::BinDir() + "/nerfvins-client",
             {"stream", "--server", srv.address(), "--dataset", dir + "/no_dataset", "--token-file",
              dir + "/token.txt", "--quiet"},
             &out);
  EXPECT_NE(out.find("sending the bearer token over PLAINTEXT"), std::string::npos) << out;
  RunCommand(testkit::BinDir() + "/nerfvins-client",
             {"stream", "--server", srv.address(), "--dataset", dir + "/no_dataset", "--token",
              "0123456789abcdef0123", "--quiet"},
             &out);
  EXPECT_NE(out.find("visible to other users"), std::string::npos) << out;
}

TEST(Security, F5_ReflectionNeedsTheTokenHealthDoesNot) {
  const std::string dir = Dir("f5r");
  std::string log;
  ASSERT_TRUE(MakeSelfSignedCert(dir, "server", &log)) << log;
  const std::string token = "0123456789abcdef0123456789abcdef";
  ServerProcess srv(dir, BaseConfig("tls: {cert_file: " + dir + "/server.crt, key_file: " + dir +
                                    "/server.key}\nauth: {tokens: [\"" + token + "\"]}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = ReadFileText(dir + "/server.crt");
  grpc::ChannelArguments args;
  args.SetSslTargetNameOverride("localhost");
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  auto channel = grpc::CreateCustomChannel(srv.address(), grpc::SslCredentials(ssl), args);
  auto health = grpc::health::v1::Health::NewStub(channel);
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    grpc::health::v1::HealthCheckRequest req;
    grpc::health::v1::HealthCheckResponse resp;
    const grpc::Status st = health->Check(&ctx, req, &resp);
    EXPECT_TRUE(st.ok()) << st.error_message();
    EXPECT_EQ(resp.status(), grpc::health::v1::HealthCheckResponse::SERVING);
  }
  auto list_services = [&](const std::string& tok, std::vector<std::string>* names) {
    auto refl = grpc::reflection::v1alpha::ServerReflection::NewStub(channel);
    grpc::ClientContext ctx;
    if (!tok.empty()) ctx.AddMetadata("authorization", "Bearer " + tok);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    auto stream = refl->ServerReflectionInfo(&ctx);
    grpc::reflection::v1alpha::ServerReflectionRequest req;
    req.set_list_services("*");
    stream->Write(req);
    stream->WritesDone();
    grpc::reflection::v1alpha::ServerReflectionResponse resp;
    while (stream->Read(&resp)) {
      for (const auto& s : resp.list_services_response().service()) names->push_back(s.name());
    }
    return stream->Finish();
  };
  std::vector<std::string> names;
  const grpc::Status no_token = list_services("", &names);
  EXPECT_FALSE(no_token.ok());
  EXPECT_TRUE(names.empty()) << "reflection answered without a token";
  std::printf("reflection without a token: %s %s\n", Code(no_token),
              no_token.error_message().c_str());
  names.clear();
  const grpc::Status with_token = list_services(token, &names);
  EXPECT_TRUE(with_token.ok()) << with_token.error_message();
  EXPECT_NE(std::find(names.begin(), names.end(), "nerfvins.v1.Localization"), names.end());
}

// ---- finding 6: client text ------------------------------------------------------------------

TEST(Security, F6_ClientTextIsCappedEscapedAndLeaksNothing) {
  const std::string dir = Dir("f6");
  fs::create_directories(dir + "/maps/room");
  std::ofstream(dir + "/maps/room/map.yaml")
      << "format: nerfvins-map\nversion: 1\nname: room\nrenderer: {name: stub}\n";
  fs::create_directories(dir + "/presets");
  std::ofstream(dir + "/presets/secret_preset.yaml") << "tracker: {num_features: 80}\n";
  ServerProcess srv(dir, BaseConfig("maps: {dir: " + dir +
                                    "/maps}\nestimator: {presets_dir: " + dir + "/presets}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  // A 1 MiB map id: NOT_FOUND with a short message.
  pb::SessionOpen open = MakeOpen(SmallStream());
  open.set_map_id(std::string(1 << 20, 'M'));
  open.mutable_t_map_world()->set_scale(1);
  open.mutable_t_map_world()->mutable_pose()->mutable_orientation()->set_w(1);
  grpc::Status st = OpenAndFinish(srv.address(), open);
  EXPECT_CODE(st, NOT_FOUND);
  EXPECT_LT(st.error_message().size(), 1024u);
  // No server paths and no lists for an unauthenticated server's callers.
  open = MakeOpen(SmallStream());
  open.set_map_id("atlantis");
  open.mutable_t_map_world()->set_scale(1);
  open.mutable_t_map_world()->mutable_pose()->mutable_orientation()->set_w(1);
  st = OpenAndFinish(srv.address(), open);
  EXPECT_CODE(st, NOT_FOUND);
  EXPECT_EQ(st.error_message().find(dir), std::string::npos) << st.error_message();
  EXPECT_EQ(st.error_message().find("room"), std::string::npos) << st.error_message();
  open = MakeOpen(SmallStream());
  open.set_preset("turbo");
  st = OpenAndFinish(srv.address(), open);
  EXPECT_CODE(st, NOT_FOUND);
  EXPECT_EQ(st.error_message().find(dir), std::string::npos) << st.error_message();
  EXPECT_EQ(st.error_message().find("secret_preset"), std::string::npos) << st.error_message();
  // A newline in client_name cannot forge a log line.
  open = MakeOpen(SmallStream());
  open.set_client_name("x\n[2026-01-01 00:00:00.000] [nerfvins] [critical] FORGED " +
                       std::string(100000, 'y'));
  {
    auto stub = Stub(srv.address());
    Probe p(stub.get());
    p.Open(open);
    ASSERT_TRUE(p.WaitSessionInfo(milliseconds(10000)));
    p.Finish();
  }
  EXPECT_TRUE(
      WaitFor([&] { return srv.Log().find("FORGED") != std::string::npos; }, milliseconds(3000)));
  const std::string log = srv.Log();
  EXPECT_EQ(log.find("\n[2026-01-01 00:00:00.000] [nerfvins] [critical] FORGED"), std::string::npos)
      << "a client forged a log line";
  size_t longest = 0;
  std::istringstream in(log);
  for (std::string line; std::getline(in, line);) longest = std::max(longest, line.size());
  std::printf("longest server log line: %zu bytes\n", longest);
  EXPECT_LT(longest, 4096u);
  EXPECT_EQ(side.Finish(), "");
}

// ---- finding 7: log flooding and unthrottled token guessing -------------------------------

TEST(Security, F7_ImuGapWarningsAreRateLimited) {
  const std::string dir = Dir("f7");
  ServerProcess srv(dir, BaseConfig());
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  {
    auto stub = Stub(srv.address());
    Probe p(stub.get());
    p.Open(MakeOpen(SmallStream(), /*with_initial_state=*/true));
    ASSERT_TRUE(p.WaitSessionInfo(milliseconds(10000)));
    pb::ClientMessage m;
    const ImuSample& s0 = SmallStream().imu[0];
    for (int i = 0; i < 5000; ++i) {  // 2 s apart: every pair is a gap
      ImuSample s = s0;
      s.t_ns = s0.t_ns + int64_t{2'000'000'000} * i;
      service::ToProto(s, m.mutable_imu()->add_samples());
    }
    p.Write(m);
    std::this_thread::sleep_for(milliseconds(2500));
    p.Finish();
  }
  const int gaps = CountLines(srv.Log(), "max_imu_gap_s");
  std::printf("IMU gap warnings logged for 5000 gaps: %d\n", gaps);
  EXPECT_GT(gaps, 0);
  EXPECT_LE(gaps, 10);
  EXPECT_EQ(side.Finish(), "");
}

TEST(Security, F7_WrongTokensAreThrottledPerPeer) {
  const std::string dir = Dir("f7t");
  const std::string token = "0123456789abcdef0123456789abcdef";
  ServerProcess srv(dir,
                    BaseConfig("auth: {tokens: [\"" + token + "\"], max_failures_per_minute: 20}\n",
                               "auth: {tokens: [\"" + token + "\"]}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address(), token);
  ASSERT_TRUE(WaitFor([&] { return Status(srv.address(), token).active_sessions() == 1; },
                      milliseconds(5000)));
  auto stub = Stub(srv.address());
  int unauthenticated = 0, throttled = 0, attempts = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (attempts < 4000 && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(4)) {
    grpc::ClientContext ctx;
    ctx.AddMetadata("authorization", "Bearer guess-" + std::to_string(attempts) + "-0000000000");
    pb::GetStatusResponse r;
    const grpc::Status st = stub->GetStatus(&ctx, pb::GetStatusRequest(), &r);
    ++attempts;
    unauthenticated += st.error_code() == grpc::StatusCode::UNAUTHENTICATED;
    throttled += st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED;
  }
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%d wrong-token attempts in %.2f s: %d checked (UNAUTHENTICATED), %d throttled\n",
              attempts, dt, unauthenticated, throttled);
  EXPECT_LE(unauthenticated, 22);
  EXPECT_GE(throttled, attempts - 22);
  const int lines = CountLines(srv.Log(), "refused");
  std::printf("refusal lines logged: %d\n", lines);
  EXPECT_LE(lines, 20);
  EXPECT_EQ(side.Finish(), "");  // its stream was admitted before the flood
}

// ---- finding 8: ListPlugins -----------------------------------------------------------------

TEST(Security, F8_ListPluginsAnswersFromACacheBuiltAtStart) {
  const std::string plugin = testkit::PluginDir() + "/libnerfvins_descriptor_testgrid.so";
  if (!fs::exists(plugin)) GTEST_SKIP() << "SKIPPED: " << plugin << " is not built";
  const std::string dir = Dir("f8");
  fs::create_directories(dir + "/plugins");
  fs::copy_file(plugin, dir + "/plugins/libnerfvins_descriptor_testgrid.so");
  ServerProcess srv(dir,
                    "log_level: info\nplugins: {use_env_path: false, use_default_dir: false, "
                    "search_dirs: [" +
                        dir + "/plugins], default_descriptor: \"\"}\n");
  ASSERT_TRUE(srv.up()) << srv.Log();
  auto stub = Stub(srv.address());
  auto list = [&] {
    grpc::ClientContext ctx;
    pb::ListPluginsResponse r;
    stub->ListPlugins(&ctx, pb::ListPluginsRequest(), &r);
    return r.plugins_size();
  };
  ASSERT_EQ(list(), 1);
  // Gone from the disk after start: the answer comes from the start-up scan.
  fs::remove(dir + "/plugins/libnerfvins_descriptor_testgrid.so");
  EXPECT_EQ(list(), 1) << "ListPlugins scanned (and loaded) the plugins again";
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 200; ++i) list();
  std::printf(
      "ListPlugins: %.3f ms per call\n",
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
          200);
}

// ---- finding 9: --check-config -------------------------------------------------------------

TEST(Security, F9_CheckConfigLoadsCertificatesAndParsesListen) {
  const std::string dir = Dir("f9");
  std::string log;
  ASSERT_TRUE(MakeSelfSignedCert(dir, "a", &log)) << log;
  ASSERT_TRUE(MakeSelfSignedCert(dir, "b", &log)) << log;
  std::ofstream(dir + "/not_pem.crt") << "this is not a certificate\n";
  struct Case {
    std::string yaml, needle;
  };
  const std::vector<Case> cases = {
      {"tls: {cert_file: " + dir + "/not_pem.crt, key_file: " + dir + "/a.key}\n", "tls.cert_file"},
      {"tls: {cert_file: " + dir + "/a.crt, key_file: " + dir + "/b.key}\n",
       "is not the private key of the certificate"},
      {"listen: \":50051\"\n", "listen"},
      {"listen: \"300.1.2.3:50051\"\n", "listen"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string cfg = dir + "/c" + std::to_string(i++) + ".yaml";
    std::ofstream(cfg) << BaseConfig() << c.yaml;
    std::string out;
    EXPECT_EQ(RunCommand(ServerExe(), {"--config", cfg, "--check-config"}, &out), 2)
        << c.yaml << out;
    EXPECT_NE(out.find(c.needle), std::string::npos) << c.yaml << out;
  }
  const std::string good = dir + "/good.yaml";
  std::ofstream(good) << BaseConfig() << "tls: {cert_file: " << dir << "/a.crt, key_file: " << dir
                      << "/a.key}\n";
  std::string out;
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", good, "--check-config"}, &out), 0) << out;
}

// ---- finding 10: input checks ----------------------------------------------------------------

TEST(Security, F10_InputChecksHoldAtTheLimits) {
  const std::string dir = Dir("f10");
  ServerProcess srv(dir, BaseConfig());
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address());
  const service::testing::SyntheticStream& s = SmallStream();
  // A frame about 9.2e18 ns ahead of the IMU, with a camera time offset of
  // +0.5 s: t_cam + offset used to wrap around to a negative imu time.
  pb::Frame f = MakeFrame(s, 0);
  f.set_t_ns(std::numeric_limits<int64_t>::max() - 100'000'000);
  pb::SessionOpen shifted = MakeOpen(s, /*with_initial_state=*/false);
  shifted.mutable_calibration()->mutable_camera()->set_time_offset_s(0.5);
  grpc::Status st = SendFrameAfterImu(srv.address(), f, &shifted);
  EXPECT_FALSE(st.ok());
  EXPECT_TRUE(st.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
              st.error_code() == grpc::StatusCode::FAILED_PRECONDITION)
      << Code(st) << " " << st.error_message();
  // A half-truncated JPEG.
  pb::Frame jpg = MakeFrame(s, 0, pb::Frame::JPEG);
  jpg.set_data(jpg.data().substr(0, jpg.data().size() / 2));
  st = SendFrameAfterImu(srv.address(), jpg);
  EXPECT_CODE(st, INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("truncated"), std::string::npos) << st.error_message();
  // fx = 1e-300.
  pb::SessionOpen open = MakeOpen(s);
  open.mutable_calibration()->mutable_camera()->set_fx(1e-300);
  st = OpenAndFinish(srv.address(), open);
  EXPECT_CODE(st, INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("fx"), std::string::npos) << st.error_message();
  // IMU values of 1e300.
  {
    auto stub = Stub(srv.address());
    Probe p(stub.get());
    p.Open(MakeOpen(s));
    ASSERT_TRUE(p.WaitSessionInfo(milliseconds(10000)));
    pb::ClientMessage m;
    service::ToProto(s.imu[0], m.mutable_imu()->add_samples());
    m.mutable_imu()->mutable_samples(0)->mutable_gyro()->set_x(1e300);
    p.Write(m);
    st = p.Finish();
    EXPECT_CODE(st, INVALID_ARGUMENT);
    EXPECT_NE(st.error_message().find("gyro.x"), std::string::npos) << st.error_message();
  }
  EXPECT_TRUE(srv.Alive());
  EXPECT_EQ(side.Finish(), "");
}

// ---- finding 11: shutdown ---------------------------------------------------------------------

TEST(Security, F11_SigtermDrainsQueuedPoses) {
  const std::string dir = Dir("f11");
  ServerProcess srv(dir, BaseConfig("queues: {responses: 1000}\nshutdown_deadline_s: 10\n",
                                    "queues: {responses: 1000}\nshutdown_deadline_s: 10\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  // A client with a tiny receive window that reads nothing until SIGTERM:
  // the poses queue up in the server.
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  auto stub = pb::Localization::NewStub(Channel(srv.address(), args));
  grpc::ClientContext ctx;
  auto stream = stub->Localize(&ctx);
  const service::testing::SyntheticStream& s = SmallStream();
  pb::ClientMessage open;
  *open.mutable_open() = MakeOpen(s);
  open.mutable_open()->set_lossless(true);
  ASSERT_TRUE(stream->Write(open));
  int frames = 0;
  for (const pb::ClientMessage& m : MakeDataMessages(s)) {
    ASSERT_TRUE(stream->Write(m));
    frames += m.has_frame();
  }
  ASSERT_TRUE(WaitFor(
      [&] {
        const pb::GetStatusResponse r = Status(srv.address());
        return r.sessions_size() == 1 && r.sessions(0).frames_processed() == frames;
      },
      milliseconds(30000)));
  srv.proc().Signal(SIGTERM);
  std::this_thread::sleep_for(milliseconds(300));
  int poses = 0;
  pb::ServerMessage m;
  while (stream->Read(&m)) poses += m.has_pose();
  const grpc::Status st = stream->Finish();
  std::printf("after SIGTERM the client read %d of %d poses\n", poses, frames);
  EXPECT_EQ(poses, frames) << "queued poses were discarded";
  EXPECT_CODE(st, UNAVAILABLE);
  EXPECT_EQ(srv.proc().Wait(milliseconds(15000)), 0) << srv.Log();
}

TEST(Security, F11_SecondSigtermExitsAtOnce) {
  const std::string dir = Dir("f11b");
  ServerProcess srv(dir, BaseConfig("queues: {responses: 1000}\nshutdown_deadline_s: 30\n",
                                    "queues: {responses: 1000}\nshutdown_deadline_s: 30\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  // A stream that holds the shutdown: its poses wait, the client never reads.
  grpc::ChannelArguments args;
  args.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  args.SetInt(GRPC_ARG_HTTP2_STREAM_LOOKAHEAD_BYTES, 1024);
  auto stub = pb::Localization::NewStub(Channel(srv.address(), args));
  grpc::ClientContext ctx;
  auto stream = stub->Localize(&ctx);
  pb::ClientMessage open;
  *open.mutable_open() = MakeOpen(SmallStream());
  open.mutable_open()->set_lossless(true);
  stream->Write(open);
  for (const pb::ClientMessage& m : MakeDataMessages(SmallStream())) stream->Write(m);
  std::this_thread::sleep_for(milliseconds(1500));
  srv.proc().Signal(SIGTERM);
  std::this_thread::sleep_for(milliseconds(500));
  EXPECT_LT(srv.proc().Wait(milliseconds(0)), 0) << "the first SIGTERM should wait for the drain";
  const auto t0 = std::chrono::steady_clock::now();
  srv.proc().Signal(SIGTERM);
  const int code = srv.proc().Wait(milliseconds(10000));
  const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("second SIGTERM: exit %d after %.2f s\n", code, dt);
  EXPECT_EQ(code, 1) << srv.Log();
  EXPECT_LT(dt, 2.0);
  ctx.TryCancel();
}

// ---- all together ----------------------------------------------------------------------------

TEST(Security, AllProbesTogetherSideSessionLosesNothing) {
  const std::string dir = Dir("all");
  const std::string token = "0123456789abcdef0123456789abcdef";
  ServerProcess srv(dir, BaseConfig("max_sessions: 24\nqueues: {responses: 8}\n"
                                    "auth: {tokens: [\"" +
                                        token +
                                        "\"]}\n"
                                        "limits: {open_timeout_s: 2, slow_reader_timeout_s: 2}\n",
                                    "max_sessions: 24\nauth: {tokens: [\"" + token + "\"]}\n"));
  ASSERT_TRUE(srv.up()) << srv.Log();
  SideSession side(srv.address(), token);
  const service::testing::SyntheticStream& s = SmallStream();
  std::vector<std::thread> probes;
  std::atomic<int> failures{0};
  auto expect_refused = [&](const grpc::Status& st) {
    if (st.ok()) ++failures;
  };
  auto authed_open = [&](pb::SessionOpen open) {
    auto stub = Stub(srv.address());
    Probe p(stub.get(), token);
    p.Open(open);
    for (const pb::ClientMessage& m : MakeDataMessages(s))
      if (p.ended() || !p.Write(m)) break;
    return p.Finish();
  };
  // 1: overrides.
  probes.emplace_back([&] {
    for (const char* y : {"tracker: {grid_cols: 65536, grid_rows: 65536}",
                          "slam: {max_features: 100000000}", "initializer: {window_s: 1e9}"}) {
      pb::SessionOpen open = MakeOpen(s);
      open.set_estimator_overrides_yaml(y);
      expect_refused(authed_open(open));
    }
  });
  // 2: PNG bombs.
  probes.emplace_back([&] {
    const std::string bomb = PngBomb(16384, 16);
    for (int i = 0; i < 3; ++i) {
      auto stub = Stub(srv.address());
      Probe p(stub.get(), token);
      p.Open(MakeOpen(s));
      p.WaitSessionInfo(milliseconds(10000));
      for (const pb::ClientMessage& m : MakeDataMessages(s)) {
        if (m.has_frame()) break;
        p.Write(m);
      }
      pb::ClientMessage f;
      *f.mutable_frame() = MakeFrame(s, 0, pb::Frame::PNG);
      f.mutable_frame()->set_data(bomb);
      p.Write(f);
      expect_refused(p.Finish());
    }
  });
  // 3: silent streams.
  probes.emplace_back([&] {
    auto stub = Stub(srv.address());
    std::vector<std::unique_ptr<Probe>> silent;
    for (int i = 0; i < 12; ++i) silent.push_back(std::make_unique<Probe>(stub.get(), token));
    for (auto& p : silent) {
      p->WaitEnded(milliseconds(10000));
      expect_refused(p->Finish(milliseconds(1000)));
    }
  });
  // 4: a non-reader.
  probes.emplace_back([&] {
    int n = 0;
    NeverRead(srv.address(), 4.0, &n, token);
  });
  // 6 + 10: hostile text and values.
  probes.emplace_back([&] {
    pb::SessionOpen open = MakeOpen(s);
    open.set_map_id(std::string(1 << 20, 'M'));
    open.mutable_t_map_world()->set_scale(1);
    open.mutable_t_map_world()->mutable_pose()->mutable_orientation()->set_w(1);
    expect_refused(authed_open(open));
    open = MakeOpen(s);
    open.mutable_calibration()->mutable_camera()->set_fx(1e-300);
    expect_refused(authed_open(open));
  });
  // 7: wrong tokens.
  probes.emplace_back([&] {
    auto stub = Stub("localhost:" + srv.address().substr(srv.address().rfind(':') + 1));
    for (int i = 0; i < 500; ++i) {
      grpc::ClientContext ctx;
      ctx.AddMetadata("authorization", "Bearer wrong-wrong-wrong-" + std::to_string(i));
      pb::GetStatusResponse r;
      if (stub->GetStatus(&ctx, pb::GetStatusRequest(), &r).ok()) ++failures;
    }
  });
  long peak = 0;
  std::atomic<bool> sampling{true};
  std::thread sampler([&] {
    while (sampling) {
      peak = std::max(peak, srv.PeakRssKb());
      std::this_thread::sleep_for(milliseconds(100));
    }
  });
  for (auto& t : probes) t.join();
  sampling = false;
  sampler.join();
  peak = std::max(peak, srv.PeakRssKb());
  const std::string side_result = side.Finish();
  std::printf("all probes together: side session sent %d frames: %s; server peak RSS %.1f MiB\n",
              side.frames_sent(), side_result.empty() ? "every pose arrived" : side_result.c_str(),
              peak / 1024.0);
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(side_result, "");
  EXPECT_LT(peak, 1024 * 1024) << "peak RSS above 1 GiB";
  EXPECT_TRUE(srv.Alive()) << srv.Log();
}

}  // namespace
}  // namespace nerfvins::security
