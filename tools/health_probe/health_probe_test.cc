// RunHealthProbe and the nerfvins-health-probe exit codes against in-process
// gRPC servers with the default health service (what nerfvins-server uses).
#include "tools/health_probe/health_probe.h"

#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <cstdlib>
#include <memory>
#include <string>

#include "tests/testkit/testkit.h"

namespace nerfvins::health_probe {
namespace {

// Answers every method no other service handles with UNIMPLEMENTED (what a
// server does for an unknown method); it also gives the server the callback
// service it needs to start.
class UnimplementedGenericService final : public grpc::CallbackGenericService {
  grpc::ServerGenericBidiReactor* CreateReactor(grpc::GenericCallbackServerContext*) override {
    class Reactor final : public grpc::ServerGenericBidiReactor {
     public:
      Reactor() { Finish(grpc::Status(grpc::StatusCode::UNIMPLEMENTED, "no such method")); }
      void OnDone() override { delete this; }
    };
    return new Reactor;
  }
};

// A loopback server on a free port, with or without the health service.
struct TestServer {
  std::unique_ptr<UnimplementedGenericService> generic;  // outlives the server
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::string address() const { return "127.0.0.1:" + std::to_string(port); }
};

TestServer StartServer(bool health) {
  grpc::EnableDefaultHealthCheckService(health);
  TestServer t;
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &t.port);
  t.generic = std::make_unique<UnimplementedGenericService>();
  builder.RegisterCallbackGenericService(t.generic.get());
  t.server = builder.BuildAndStart();
  grpc::EnableDefaultHealthCheckService(true);
  return t;
}

HealthProbeOptions Options(const std::string& address) {
  HealthProbeOptions o;
  o.address = address;
  o.timeout_s = 5.0;
  return o;
}

TEST(HealthProbeTest, ServingServer) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  ASSERT_GT(t.port, 0);
  Result<HealthProbeResult> r = RunHealthProbe(Options(t.address()));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->status, ServingStatus::kServing);
  EXPECT_GE(r->elapsed_ms, 0.0);
  t.server->Shutdown();
}

TEST(HealthProbeTest, NamedServiceServingAndNotServing) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  grpc::HealthCheckServiceInterface* health = t.server->GetHealthCheckService();
  ASSERT_NE(health, nullptr);
  health->SetServingStatus("nerfvins.v1.Localization", true);
  HealthProbeOptions o = Options(t.address());
  o.service = "nerfvins.v1.Localization";
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->status, ServingStatus::kServing);

  health->SetServingStatus("nerfvins.v1.Localization", false);
  r = RunHealthProbe(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->status, ServingStatus::kNotServing);
  t.server->Shutdown();
}

TEST(HealthProbeTest, HealthShutdownIsNotServing) {
  // What LocalizationServer::Shutdown does first.
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  t.server->GetHealthCheckService()->Shutdown();
  Result<HealthProbeResult> r = RunHealthProbe(Options(t.address()));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->status, ServingStatus::kNotServing);
  t.server->Shutdown();
}

TEST(HealthProbeTest, UnknownServiceIsNotFound) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  HealthProbeOptions o = Options(t.address());
  o.service = "no.such.Service";
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound) << r.status().ToString();
  EXPECT_NE(r.status().message().find("no.such.Service"), std::string::npos);
  t.server->Shutdown();
}

TEST(HealthProbeTest, NoHealthServiceIsUnimplemented) {
  TestServer t = StartServer(false);
  ASSERT_NE(t.server, nullptr);
  HealthProbeOptions o = Options(t.address());
  o.timeout_s = 2.0;
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnimplemented) << r.status().ToString();
  t.server->Shutdown();
}

TEST(HealthProbeTest, NothingListeningIsUnavailableAtOnce) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  const std::string address = t.address();
  t.server->Shutdown();
  t.server.reset();
  HealthProbeOptions o = Options(address);
  o.timeout_s = 20.0;
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnavailable) << r.status().ToString();
  EXPECT_NE(r.status().message().find(address), std::string::npos) << r.status().message();
}

TEST(HealthProbeTest, WaitForReadyHonoursTheDeadline) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  const std::string address = t.address();
  t.server->Shutdown();
  t.server.reset();
  HealthProbeOptions o = Options(address);
  o.timeout_s = 0.5;
  o.wait_for_ready = true;
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDeadlineExceeded) << r.status().ToString();
}

TEST(HealthProbeTest, ValidateNamesTheOption) {
  HealthProbeOptions o;
  o.timeout_s = -1;
  Status s = o.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("timeout_s"), std::string::npos) << s.message();
  o = HealthProbeOptions();
  o.address = "";
  EXPECT_NE(o.Validate().message().find("address"), std::string::npos);
  o = HealthProbeOptions();
  o.ca_file = "/x.pem";
  EXPECT_FALSE(o.Validate().ok());
  o.tls = true;
  EXPECT_TRUE(o.Validate().ok());
}

TEST(HealthProbeTest, MissingCaFileIsNotFound) {
  HealthProbeOptions o;
  o.tls = true;
  o.ca_file = "/nonexistent/ca.pem";
  Result<HealthProbeResult> r = RunHealthProbe(o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("/nonexistent/ca.pem"), std::string::npos);
}

#ifdef NERFVINS_HEALTH_PROBE_EXE
/// Runs the probe; on an exit code other than 0 or 1 (a crash, or a
/// sanitizer's report: TSan exits 66) its output is printed for diagnosis.
int RunProbe(const std::string& args) {
  const std::string log = nerfvins::testkit::MakeTempDir("probe") + "/probe.log";
  const std::string cmd =
      std::string(NERFVINS_HEALTH_PROBE_EXE) + " " + args + " >'" + log + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  const int code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  if (code != 0 && code != 1) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    std::printf("probe %s exited with %d; its output:\n%s\n", args.c_str(), code, ss.str().c_str());
  }
  return code;
}

TEST(HealthProbeCliTest, ExitCodesAreDockersContract) {
  TestServer t = StartServer(true);
  ASSERT_NE(t.server, nullptr);
  EXPECT_EQ(RunProbe("--address " + t.address()), 0);
  EXPECT_EQ(RunProbe("--address " + t.address() + " --service no.such.Service"), 1);
  t.server->GetHealthCheckService()->Shutdown();
  EXPECT_EQ(RunProbe("--address " + t.address()), 1);
  const std::string address = t.address();
  t.server->Shutdown();
  t.server.reset();
  EXPECT_EQ(RunProbe("--address " + address + " --timeout 2"), 1);
  EXPECT_EQ(RunProbe("--timeout -3"), 1);
  EXPECT_EQ(RunProbe("--no-such-flag"), 1);
  EXPECT_EQ(RunProbe("--help"), 0);
}
#endif

}  // namespace
}  // namespace nerfvins::health_probe
