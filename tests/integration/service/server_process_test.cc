// The real nerfvins-server binary as a subprocess: config errors at start,
// health service, reflection, and the SIGTERM drain. This binary links no
// server code (only the API stubs), so the health / reflection client protos
// declared in protos/ cannot clash with the server's.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "nerfvins/v1/localization.grpc.pb.h"
#include "nv_test_health.grpc.pb.h"
#include "nv_test_reflection.grpc.pb.h"
#include "tests/integration/service/process_util.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service::testing {
namespace {

namespace pb = ::nerfvins::v1;
using std::chrono::milliseconds;

std::string ServerExe() { return nerfvins::testkit::BinDir() + "/nerfvins-server"; }

std::string WriteConfig(const std::string& dir, const std::string& name, const std::string& yaml) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << yaml;
  return path;
}

/// A running server: waits for its port file.
struct ServerProcess {
  ServerProcess(const std::string& dir, const std::string& yaml) {
    const std::string cfg = WriteConfig(dir, "server.yaml", yaml);
    port_file = dir + "/port.txt";
    proc = std::make_unique<Subprocess>(
        ServerExe(),
        std::vector<std::string>{"--config", cfg, "--listen", "127.0.0.1:0", "--port-file",
                                 port_file},
        dir + "/server.log");
    const bool up =
        WaitFor([&] { return std::filesystem::exists(port_file); }, milliseconds(20000));
    EXPECT_TRUE(up) << proc->Log();
    if (up) address = "127.0.0.1:" + std::to_string(std::stoi(ReadFileText(port_file)));
  }
  std::unique_ptr<Subprocess> proc;
  std::string port_file;
  std::string address;
};

const char* kBaseConfig = R"(
max_sessions: 4
shutdown_deadline_s: 3
log_level: info
plugins: {use_env_path: false, default_descriptor: ""}
)";

TEST(ServerProcess, InvalidConfigsExitAtStartNamingTheKey) {
  const std::string dir = nerfvins::testkit::MakeTempDir("bad_configs");
  struct Case {
    std::string yaml;
    std::string key;
  };
  const std::vector<Case> cases = {
      {"queues: {frames: 0}\n", "queues.frames"},
      {"max_sessions: -1\n", "max_sessions"},
      {"tls: {cert_file: /nonexistent/server.crt, key_file: /nonexistent/server.key}\n",
       "tls.cert_file"},
      {"auth: {token_file: /nonexistent/tokens.txt}\n", "auth.token_file"},
      {"estimator: {presets_dir: /nonexistent/presets}\n", "estimator.presets_dir"},
      {"calibrations: {d455: {camchain: /nonexistent/c.yaml, imu: /nonexistent/i.yaml}}\n",
       "calibrations.d455.camchain"},
      {"keepalive: {time_seconds: 3}\n", "keepalive.time_seconds"},
      {"maps: {dir: /nonexistent/maps}\n", "maps.dir"},
      {"listen: [\n", "YAML parse error"},
  };
  int i = 0;
  for (const Case& c : cases) {
    const std::string cfg = WriteConfig(dir, "bad" + std::to_string(i++) + ".yaml", c.yaml);
    std::string out;
    const int code = RunCommand(ServerExe(), {"--config", cfg}, &out, milliseconds(20000));
    EXPECT_EQ(code, 2) << c.yaml << "\n" << out;
    EXPECT_NE(out.find(c.key), std::string::npos) << "output does not name '" << c.key << "':\n"
                                                  << out;
    EXPECT_NE(out.find("invalid config"), std::string::npos) << out;
  }
  std::string out;
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", dir + "/missing.yaml"}, &out), 2) << out;
  EXPECT_NE(out.find("missing.yaml"), std::string::npos) << out;
  EXPECT_NE(RunCommand(ServerExe(), {}, &out), 0) << out;  // --config is required
  EXPECT_NE(out.find("--config"), std::string::npos) << out;
  const std::string ok = WriteConfig(dir, "ok.yaml", kBaseConfig);
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", ok, "--check-config"}, &out), 0) << out;
  EXPECT_EQ(RunCommand(ServerExe(), {"--config", ok, "--listen", "nonsense"}, &out), 2) << out;
  EXPECT_NE(out.find("listen"), std::string::npos) << out;
}

TEST(ServerProcess, RepositoryConfigsAreValid) {
  const std::string config = nerfvins::testkit::SourceDir() + "/config";
  std::vector<std::string> files = {"server.yaml", "server_lossless.yaml"};
  // server_auth.yaml reads config/secrets/tokens.txt, which is never
  // committed: check a copy beside secrets made as a user would make them.
  {
    const std::string dir = nerfvins::testkit::MakeTempDir("auth_config");
    std::string out;
    ASSERT_EQ(RunCommand(nerfvins::testkit::SourceDir() + "/docker/secrets-init.sh",
                         {"--dir", dir + "/secrets"}, &out),
              0)
        << out;
    std::ofstream(dir + "/server_auth.yaml") << ReadFileText(config + "/server_auth.yaml");
    EXPECT_EQ(
        RunCommand(ServerExe(), {"--config", dir + "/server_auth.yaml", "--check-config"}, &out), 0)
        << out;
    // Without the secrets it is refused, naming the key.
    std::filesystem::remove_all(dir + "/secrets");
    EXPECT_EQ(
        RunCommand(ServerExe(), {"--config", dir + "/server_auth.yaml", "--check-config"}, &out), 2)
        << out;
    EXPECT_NE(out.find("auth.token_file"), std::string::npos) << out;
  }
  // server_d455.yaml names the shared calibration by the relative path of a
  // checkout next to ../shared; it is checked only where that path exists.
  const std::string d455 = config + "/../../shared/data/calib/ar_table_d455";
  if (std::filesystem::exists(d455)) {
    files.push_back("server_d455.yaml");
  } else {
    std::printf(
        "note: server_d455.yaml not checked: it names %s, which does not exist "
        "(the shared data is not next to this checkout)\n",
        d455.c_str());
  }
  for (const std::string& f : files) {
    std::string out;
    EXPECT_EQ(RunCommand(ServerExe(), {"--config", config + "/" + f, "--check-config"}, &out), 0)
        << f << ":\n"
        << out;
  }
}

TEST(ServerProcess, AddressInUseExitsNonZero) {
  const std::string dir = nerfvins::testkit::MakeTempDir("addr_in_use");
  ServerProcess a(dir, kBaseConfig);
  ASSERT_FALSE(a.address.empty());
  const std::string cfg = WriteConfig(dir, "second.yaml", kBaseConfig);
  std::string out;
  EXPECT_EQ(
      RunCommand(ServerExe(), {"--config", cfg, "--listen", a.address}, &out, milliseconds(20000)),
      3)
      << out;
  EXPECT_NE(out.find("listen"), std::string::npos) << out;
}

TEST(ServerProcess, HealthAndReflection) {
  const std::string dir = nerfvins::testkit::MakeTempDir("health");
  ServerProcess srv(dir, kBaseConfig);
  ASSERT_FALSE(srv.address.empty());
  auto channel = grpc::CreateChannel(srv.address, grpc::InsecureChannelCredentials());

  auto health = grpc::health::v1::Health::NewStub(channel);
  for (const std::string service : {"", "nerfvins.v1.Localization"}) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    grpc::health::v1::HealthCheckRequest req;
    req.set_service(service);
    grpc::health::v1::HealthCheckResponse resp;
    grpc::Status st = health->Check(&ctx, req, &resp);
    ASSERT_TRUE(st.ok()) << "'" << service << "': " << st.error_message();
    EXPECT_EQ(resp.status(), grpc::health::v1::HealthCheckResponse::SERVING) << service;
  }

  auto refl = grpc::reflection::v1alpha::ServerReflection::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  auto stream = refl->ServerReflectionInfo(&ctx);
  grpc::reflection::v1alpha::ServerReflectionRequest req;
  req.set_list_services("*");
  ASSERT_TRUE(stream->Write(req));
  stream->WritesDone();
  grpc::reflection::v1alpha::ServerReflectionResponse resp;
  ASSERT_TRUE(stream->Read(&resp));
  ASSERT_TRUE(resp.has_list_services_response()) << resp.DebugString();
  std::vector<std::string> names;
  for (const auto& s : resp.list_services_response().service()) names.push_back(s.name());
  EXPECT_NE(std::find(names.begin(), names.end(), "nerfvins.v1.Localization"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "grpc.health.v1.Health"), names.end());
  while (stream->Read(&resp)) {
  }
  EXPECT_TRUE(stream->Finish().ok());
}

TEST(ServerProcess, SigtermEndsStreamsWithUnavailableAndExitsZero) {
  const std::string dir = nerfvins::testkit::MakeTempDir("sigterm");
  ServerProcess srv(dir, kBaseConfig);
  ASSERT_FALSE(srv.address.empty());
  auto stub = pb::Localization::NewStub(
      grpc::CreateChannel(srv.address, grpc::InsecureChannelCredentials()));

  // An open session (VIO, static init) that keeps waiting for data.
  grpc::ClientContext ctx;
  auto stream = stub->Localize(&ctx);
  pb::ClientMessage open;
  pb::SessionOpen* o = open.mutable_open();
  pb::CameraCalibration* c = o->mutable_calibration()->mutable_camera();
  c->set_model(pb::CameraCalibration::PINHOLE);
  c->set_width(64);
  c->set_height(48);
  c->set_fx(50);
  c->set_fy(50);
  c->set_cx(31.5);
  c->set_cy(23.5);
  c->mutable_t_imu_cam()->mutable_orientation()->set_w(1);
  pb::ImuNoise* n = o->mutable_calibration()->mutable_imu();
  n->set_gyro_noise_density(1e-4);
  n->set_gyro_random_walk(1e-5);
  n->set_accel_noise_density(1e-3);
  n->set_accel_random_walk(1e-4);
  n->set_rate_hz(200);
  ASSERT_TRUE(stream->Write(open));
  pb::ServerMessage first;
  ASSERT_TRUE(stream->Read(&first)) << srv.proc->Log();
  ASSERT_TRUE(first.has_session_info());

  const auto t0 = std::chrono::steady_clock::now();
  srv.proc->Signal(SIGTERM);
  pb::ServerMessage m;
  while (stream->Read(&m)) {
  }
  const grpc::Status st = stream->Finish();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::UNAVAILABLE) << st.error_message();
  EXPECT_NE(st.error_message().find("server shutting down"), std::string::npos)
      << st.error_message();
  const int code = srv.proc->Wait(milliseconds(10000));
  EXPECT_EQ(code, 0) << srv.proc->Log();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);

  // Nothing listens any more.
  auto after = pb::Localization::NewStub(
      grpc::CreateChannel(srv.address, grpc::InsecureChannelCredentials()));
  grpc::ClientContext ctx2;
  ctx2.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(500));
  pb::GetStatusResponse r;
  EXPECT_FALSE(after->GetStatus(&ctx2, pb::GetStatusRequest(), &r).ok());
}

}  // namespace
}  // namespace nerfvins::service::testing
