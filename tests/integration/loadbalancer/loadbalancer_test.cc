// The nginx gRPC load balancer of docker/ on loopback: two real
// nerfvins-server processes, nginx (/usr/sbin/nginx, as the current user,
// daemon off, everything in a temp prefix) with a config rendered from
// docker/nginx/nginx.conf.template by docker/nginx/render-nginx-conf.sh (the
// same files the lb container uses), and `nerfvins-client loadtest` streaming
// the synthetic dataset through nginx. Checks that poses come back, that both
// replicas served sessions (GetStatus sessions_total of each), failover
// when a replica is down, and clean shutdowns. Skips loudly without nginx.
//
// Also checks docker/config/server.yaml with `nerfvins-server --check-config`
// (container paths mapped onto the build tree).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "client/loadtest/testdata.h"
#include "nerfvins/client.h"
#include "tests/integration/service/process_util.h"
#include "tests/testkit/testkit.h"
#include "tools/health_probe/health_probe.h"

namespace nerfvins {
namespace {

namespace fs = std::filesystem;
using service::testing::ReadFileText;
using service::testing::RunCommand;
using service::testing::Subprocess;
using service::testing::WaitFor;
using namespace std::chrono_literals;

constexpr const char* kNginx = "/usr/sbin/nginx";

// A free loopback TCP port (bound, read, released: nginx binds it right after).
int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof(a);
  int port = -1;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
    port = ntohs(a.sin_port);
  close(fd);
  return port;
}

struct ServerProcess {
  std::unique_ptr<Subprocess> process;
  std::string address;
};

class LoadBalancerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(kNginx)) {
      GTEST_SKIP() << "SKIPPED: nginx is not installed (" << kNginx
                   << " missing; Debian package nginx): the gRPC load-balancer test cannot run";
    }
    dir_ = testkit::MakeTempDir("loadbalancer");
    bin_ = testkit::BinDir();
    docker_ = testkit::SourceDir() + "/docker";
    std::ofstream(dir_ + "/server.yaml")
        << "listen: \"127.0.0.1:0\"\n"
           "log_level: info\n"
           "shutdown_deadline_s: 2\n"
           "plugins: {use_env_path: false, default_descriptor: \"\"}\n";
  }

  void TearDown() override {
    if (nginx_) {
      nginx_->Signal(SIGQUIT);
      nginx_->Wait(10s);
    }
    for (ServerProcess& s : servers_) {
      if (s.process) {
        s.process->Signal(SIGTERM);
        s.process->Wait(10s);
      }
    }
  }

  // Starts a nerfvins-server on a free port; false (with a failure) on error.
  bool StartServer() {
    const int i = static_cast<int>(servers_.size());
    const std::string port_file = dir_ + "/server" + std::to_string(i) + ".port";
    ServerProcess s;
    s.process = std::make_unique<Subprocess>(
        bin_ + "/nerfvins-server",
        std::vector<std::string>{"--config", dir_ + "/server.yaml", "--port-file", port_file},
        dir_ + "/server" + std::to_string(i) + ".log");
    const bool up = WaitFor([&] { return fs::exists(port_file); }, 30s);
    EXPECT_TRUE(up) << "nerfvins-server " << i << " did not start:\n" << s.process->Log();
    if (!up) return false;
    std::string port = ReadFileText(port_file);
    while (!port.empty() && std::isspace(static_cast<unsigned char>(port.back()))) port.pop_back();
    s.address = "127.0.0.1:" + port;
    servers_.push_back(std::move(s));
    return true;
  }

  // Renders the template for the running servers and starts nginx on a free
  // port (a few tries: another process may take the port between FreePort
  // and nginx's bind).
  bool StartNginx() {
    const std::string runtime = dir_ + "/nginx";
    fs::create_directories(runtime);
    for (int attempt = 0; attempt < 3; ++attempt) {
      const int port = FreePort();
      EXPECT_GT(port, 0);
      if (port <= 0) return false;
      lb_address_ = "127.0.0.1:" + std::to_string(port);
      std::vector<std::string> args = {docker_ + "/nginx/render-nginx-conf.sh",
                                       "--listen",
                                       lb_address_,
                                       "--runtime-dir",
                                       runtime,
                                       "--workers",
                                       "1"};
      for (const ServerProcess& s : servers_) {
        args.push_back("--backend");
        args.push_back(s.address);
      }
      std::string conf;
      const int rc = RunCommand("/bin/bash", args, &conf);
      EXPECT_EQ(rc, 0) << conf;
      if (rc != 0) return false;
      std::ofstream(runtime + "/nginx.conf") << conf;
      std::string test_out;
      const int t =
          RunCommand(kNginx, {"-t", "-p", runtime, "-c", runtime + "/nginx.conf"}, &test_out);
      EXPECT_EQ(t, 0) << "nginx -t rejects the rendered config:\n" << test_out << "\n" << conf;
      if (t != 0) return false;
      nginx_ = std::make_unique<Subprocess>(
          kNginx, std::vector<std::string>{"-p", runtime, "-c", runtime + "/nginx.conf"},
          dir_ + "/nginx.log");
      // Ready when a gRPC health check through nginx reaches a replica.
      health_probe::HealthProbeOptions ho;
      ho.address = lb_address_;
      ho.timeout_s = 10;
      ho.wait_for_ready = true;
      Result<health_probe::HealthProbeResult> h = health_probe::RunHealthProbe(ho);
      if (h.ok()) {
        EXPECT_EQ(h->status, health_probe::ServingStatus::kServing);
        return h->status == health_probe::ServingStatus::kServing;
      }
      const int code = nginx_->Wait(100ms);
      const std::string log = nginx_->Log() + ReadFileText(runtime + "/error.log");
      nginx_.reset();
      if (code >= 0 && log.find("Address already in use") != std::string::npos) continue;
      ADD_FAILURE() << "nginx did not proxy the health check: " << h.status().ToString() << "\n"
                    << log;
      return false;
    }
    ADD_FAILURE() << "nginx could not bind a free port in 3 tries";
    return false;
  }

  std::string WriteDataset() {
    const std::string ds = dir_ + "/dataset";
    service::testing::SyntheticStreamOptions so;
    so.width = 160;
    so.height = 120;
    so.imu_rate_hz = 400;
    so.cam_rate_hz = 30;
    so.duration_s = 3.0;
    const Status s = client::loadtest::WriteSyntheticAslDataset(ds, so);
    EXPECT_TRUE(s.ok()) << s.ToString();
    return ds;
  }

  // `nerfvins-client loadtest` through nginx; returns the JSON (null on failure).
  nlohmann::json RunLoadtest(const std::string& dataset, int sessions) {
    const std::string json = dir_ + "/loadtest_" + std::to_string(sessions) + ".json";
    std::string out;
    const int rc = RunCommand(bin_ + "/nerfvins-client",
                              {"loadtest", "--server", lb_address_, "--dataset", dataset,
                               "--sessions", std::to_string(sessions), "--duration", "2",
                               "--drain-timeout", "20", "--json", json, "--quiet"},
                              &out, 180s);
    EXPECT_EQ(rc, 0) << out;
    if (rc != 0 || !fs::exists(json)) return nullptr;
    return nlohmann::json::parse(ReadFileText(json), nullptr, false);
  }

  int64_t SessionsTotal(const std::string& address) {
    client::ConnectOptions co;
    co.address = address;
    Result<std::unique_ptr<client::Client>> c = client::Client::Connect(co);
    EXPECT_TRUE(c.ok()) << c.status().ToString();
    if (!c.ok()) return -1;
    Result<client::ServerStatusInfo> st = (*c)->GetStatus(10.0);
    EXPECT_TRUE(st.ok()) << st.status().ToString();
    return st.ok() ? st->sessions_total : -1;
  }

  // Ends nginx and the servers and expects clean exits.
  void StopAll() {
    ASSERT_TRUE(nginx_);
    nginx_->Signal(SIGQUIT);  // graceful: finish the open connections, then exit
    EXPECT_EQ(nginx_->Wait(15s), 0) << nginx_->Log();
    nginx_.reset();
    for (ServerProcess& s : servers_) {
      if (!s.process) continue;
      s.process->Signal(SIGTERM);
      EXPECT_EQ(s.process->Wait(15s), 0) << s.process->Log();
      s.process.reset();
    }
  }

  std::string dir_, bin_, docker_;
  std::vector<ServerProcess> servers_;
  std::unique_ptr<Subprocess> nginx_;
  std::string lb_address_;
};

TEST_F(LoadBalancerTest, SessionsThroughNginxReachBothReplicas) {
  ASSERT_TRUE(StartServer());
  ASSERT_TRUE(StartServer());
  ASSERT_TRUE(StartNginx());
  const std::string ds = WriteDataset();

  const nlohmann::json j = RunLoadtest(ds, 4);
  ASSERT_FALSE(j.is_null());
  const nlohmann::json& run = j["runs"][0];
  EXPECT_TRUE(run["errors"].empty()) << run.dump(2);
  EXPECT_EQ(run["sessions_opened"], 4);
  EXPECT_EQ(run["frames_sent"], run["frames_scheduled"]);
  EXPECT_GT(run["poses_received"].get<int64_t>(), 0) << run.dump(2);
  EXPECT_GT(run["latency_ms"]["count"].get<int64_t>(), 0);

  // Each stream is balanced on its own: with 4 concurrent sessions both replicas served some.
  const int64_t a = SessionsTotal(servers_[0].address);
  const int64_t b = SessionsTotal(servers_[1].address);
  EXPECT_GE(a, 1) << "replica " << servers_[0].address << " served no session";
  EXPECT_GE(b, 1) << "replica " << servers_[1].address << " served no session";
  EXPECT_EQ(a + b, 4);

  // Unary calls go through too (to either replica).
  EXPECT_GE(SessionsTotal(lb_address_), 1);

  // nginx's access log names the replica of every Localize stream.
  const std::string access = ReadFileText(dir_ + "/nginx/access.log");
  int localize_a = 0, localize_b = 0;
  std::istringstream lines(access);
  for (std::string line; std::getline(lines, line);) {
    if (line.find("/nerfvins.v1.Localization/Localize") == std::string::npos) continue;
    EXPECT_NE(line.find("grpc_status=0"), std::string::npos) << line;
    if (line.find("upstream=" + servers_[0].address) != std::string::npos) ++localize_a;
    if (line.find("upstream=" + servers_[1].address) != std::string::npos) ++localize_b;
  }
  EXPECT_EQ(localize_a, a) << access;
  EXPECT_EQ(localize_b, b) << access;
  StopAll();
}

TEST_F(LoadBalancerTest, AReplicaThatIsDownIsSkipped) {
  ASSERT_TRUE(StartServer());
  ASSERT_TRUE(StartServer());
  ASSERT_TRUE(StartNginx());
  const std::string ds = WriteDataset();
  // The second replica goes away; nginx still lists it.
  servers_[1].process->Signal(SIGTERM);
  ASSERT_EQ(servers_[1].process->Wait(15s), 0) << servers_[1].process->Log();
  servers_[1].process.reset();

  const nlohmann::json j = RunLoadtest(ds, 2);
  ASSERT_FALSE(j.is_null());
  const nlohmann::json& run = j["runs"][0];
  EXPECT_TRUE(run["errors"].empty()) << run.dump(2);
  EXPECT_EQ(run["sessions_opened"], 2);
  EXPECT_GT(run["poses_received"].get<int64_t>(), 0);
  EXPECT_EQ(SessionsTotal(servers_[0].address), 2);
  StopAll();
}

TEST(DockerConfigTest, ContainerServerConfigPassesCheckConfig) {
  const std::string src = testkit::SourceDir();
  const std::string plugin = testkit::PluginDir() + "/libnerfvins_descriptor_orb.so";
  if (!fs::exists(plugin)) {
    GTEST_SKIP() << "SKIPPED: " << plugin
                 << " is not built (docker/config/server.yaml names the orb descriptor; build "
                    "nerfvins_descriptor_orb)";
  }
  const std::string dir = testkit::MakeTempDir("docker_config");
  fs::create_directories(dir + "/maps");
  std::string yaml = ReadFileText(src + "/docker/config/server.yaml");
  ASSERT_NE(yaml.find("listen: \"0.0.0.0:50051\""), std::string::npos)
      << "the container must listen on 0.0.0.0";
  // The secrets volume, filled as on a first start (docker/secrets-init.sh).
  std::string init_out;
  ASSERT_EQ(RunCommand(src + "/docker/secrets-init.sh", {"--dir", dir + "/secrets"}, &init_out), 0)
      << init_out;
  // The image's paths -> this tree.
  const std::vector<std::pair<std::string, std::string>> paths = {
      {"/opt/nerfvins/share/nerfvins/config/estimator", src + "/config/estimator"},
      {"/var/lib/nerfvins/secrets", dir + "/secrets"},
      {"/data/maps", dir + "/maps"}};
  for (const auto& [from, to] : paths) {
    ASSERT_NE(yaml.find(from), std::string::npos) << from;
    for (size_t at = yaml.find(from); at != std::string::npos; at = yaml.find(from, at + to.size()))
      yaml.replace(at, from.size(), to);
  }
  std::ofstream(dir + "/server.yaml") << yaml;
  std::string out;
  const int rc = RunCommand(testkit::BinDir() + "/nerfvins-server",
                            {"--config", dir + "/server.yaml", "--check-config"}, &out);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("is valid"), std::string::npos) << out;
}

}  // namespace
}  // namespace nerfvins
