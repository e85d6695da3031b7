// Bearer-token authentication and TLS, through the client library against a
// real server on loopback.
#include <gtest/gtest.h>

#include "nerfvins/client.h"
#include "tests/integration/service/service_test_util.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service::testing {
namespace {

using client::Client;
using client::ConnectOptions;

client::SessionOptions SessionFor(const SyntheticStream& s) {
  client::SessionOptions o;
  o.camera = s.calibration;
  o.imu_noise = s.noise;
  client::InitialState init;
  init.t_ns = s.initial_state.t_ns;
  init.T_world_imu = s.initial_state.T_world_imu;
  o.initial_state = init;
  o.lossless = true;
  o.client_name = "auth_tls_test";
  return o;
}

/// Streams the whole sequence through the client library; returns the final status.
Status StreamAll(Client& c, const SyntheticStream& s, int64_t* poses) {
  Result<std::unique_ptr<client::Session>> session = c.OpenSession(SessionFor(s));
  if (!session.ok()) return session.status();
  size_t k = 0;
  for (size_t i = 0; i < s.frame_t_ns.size(); ++i) {
    while (k < s.imu.size() && s.imu[k].t_ns <= s.frame_t_ns[i])
      NV_RETURN_IF_ERROR((*session)->PushImu(s.imu[k++]));
    NV_RETURN_IF_ERROR((*session)->PushImage(s.frame_t_ns[i], s.image.data, s.image.cols,
                                             s.image.rows, 1, client::FrameEncoding::kJpeg));
  }
  while (k < s.imu.size()) NV_RETURN_IF_ERROR((*session)->PushImu(s.imu[k++]));
  Status st = (*session)->Close("done");
  *poses = (*session)->poses_received();
  return st;
}

SyntheticStream ShortData() {
  SyntheticStreamOptions o;
  o.duration_s = 1.5;
  return MakeSyntheticStream(o);
}

TEST(Auth, TokenRequiredAndAccepted) {
  ServerOptions o = TestServerOptions();
  o.auth.tokens = {"token-A-0123456789", "token-B-0123456789"};
  TestServer srv = StartTestServer(o);
  ASSERT_TRUE(srv.server);
  const SyntheticStream data = ShortData();

  ConnectOptions none;
  none.address = srv.address;
  auto c0 = Client::Connect(none);
  ASSERT_TRUE(c0.ok()) << c0.status().ToString();
  Result<client::ServerStatusInfo> st0 = (*c0)->GetStatus();
  EXPECT_EQ(st0.status().code(), StatusCode::kUnauthenticated) << st0.status().ToString();
  EXPECT_EQ((*c0)->ListMaps().status().code(), StatusCode::kUnauthenticated);
  EXPECT_EQ((*c0)->ListPlugins().status().code(), StatusCode::kUnauthenticated);
  auto s0 = (*c0)->OpenSession(SessionFor(data));
  ASSERT_FALSE(s0.ok());
  EXPECT_EQ(s0.status().code(), StatusCode::kUnauthenticated);
  EXPECT_NE(s0.status().message().find("missing"), std::string::npos) << s0.status().message();

  ConnectOptions wrong = none;
  wrong.token = "token-C-0123456789";
  auto cw = Client::Connect(wrong);
  ASSERT_TRUE(cw.ok());
  auto sw = (*cw)->OpenSession(SessionFor(data));
  ASSERT_FALSE(sw.ok());
  EXPECT_EQ(sw.status().code(), StatusCode::kUnauthenticated);
  EXPECT_NE(sw.status().message().find("invalid bearer token"), std::string::npos);

  ConnectOptions good = none;
  good.token = "token-B-0123456789";
  auto c1 = Client::Connect(good);
  ASSERT_TRUE(c1.ok());
  Result<client::ServerStatusInfo> st1 = (*c1)->GetStatus();
  ASSERT_TRUE(st1.ok()) << st1.status().ToString();
  EXPECT_EQ(st1->max_sessions, o.max_sessions);
  int64_t poses = 0;
  Status s = StreamAll(**c1, data, &poses);
  EXPECT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(poses, static_cast<int64_t>(data.frame_t_ns.size()));
}

TEST(Tls, HandshakeWithTestCertificate) {
  const std::string dir = nerfvins::testkit::MakeTempDir("tls");
  std::string log;
  ASSERT_TRUE(MakeSelfSignedCert(dir, "server", &log)) << log;
  ASSERT_TRUE(MakeSelfSignedCert(dir, "other", &log)) << log;
  ServerOptions o = TestServerOptions();
  o.tls.cert_file = dir + "/server.crt";
  o.tls.key_file = dir + "/server.key";
  TestServer srv = StartTestServer(o);
  ASSERT_TRUE(srv.server);
  EXPECT_TRUE(srv.server->tls());
  const SyntheticStream data = ShortData();

  // Trusting the server's certificate: the handshake succeeds, calls work.
  ConnectOptions tls;
  tls.address = "localhost:" + std::to_string(srv.server->port());
  tls.tls = true;
  tls.tls_root_certs_pem = ReadFileText(dir + "/server.crt");
  tls.connect_timeout_s = 10;
  auto c = Client::Connect(tls);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  ASSERT_TRUE((*c)->GetStatus().ok());
  int64_t poses = 0;
  Status s = StreamAll(**c, data, &poses);
  EXPECT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(poses, static_cast<int64_t>(data.frame_t_ns.size()));

  // By IP (the certificate's subjectAltName has IP:127.0.0.1).
  ConnectOptions by_ip = tls;
  by_ip.address = srv.address;
  auto cip = Client::Connect(by_ip);
  ASSERT_TRUE(cip.ok()) << cip.status().ToString();
  EXPECT_TRUE((*cip)->GetStatus().ok());

  // Trusting another certificate: the handshake fails.
  ConnectOptions untrusted = tls;
  untrusted.tls_root_certs_pem = ReadFileText(dir + "/other.crt");
  untrusted.connect_timeout_s = 2;
  auto cu = Client::Connect(untrusted);
  ASSERT_FALSE(cu.ok());
  EXPECT_EQ(cu.status().code(), StatusCode::kUnavailable);

  // Plaintext against the TLS port: no connection.
  ConnectOptions plain;
  plain.address = srv.address;
  plain.connect_timeout_s = 2;
  auto cp = Client::Connect(plain);
  EXPECT_FALSE(cp.ok());
}

}  // namespace
}  // namespace nerfvins::service::testing
