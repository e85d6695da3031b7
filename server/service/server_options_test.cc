#include "server/service/server_options.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "server/service/session_factory.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service {
namespace {

Result<ServerOptions> Parse(const std::string& yaml, const std::string& base = "") {
  return ParseServerOptions(yaml, "test.yaml", base);
}

void ExpectError(const std::string& yaml, const std::string& needle) {
  Result<ServerOptions> r = Parse(yaml);
  ASSERT_FALSE(r.ok()) << "accepted: " << yaml;
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
  EXPECT_NE(r.status().message().find(needle), std::string::npos)
      << "message '" << r.status().message() << "' does not name '" << needle << "'";
  EXPECT_NE(r.status().message().find("test.yaml"), std::string::npos) << r.status().message();
}

TEST(ServerOptions, DefaultsAreValid) {
  ServerOptions o;
  EXPECT_TRUE(o.Validate().ok()) << o.Validate().ToString();
  EXPECT_EQ(o.listen, "127.0.0.1:50051");
  Result<ServerOptions> r = Parse("");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->max_sessions, 16);
}

TEST(ServerOptions, ParsesEveryKey) {
  const std::string yaml = R"(
listen: "0.0.0.0:6000"
tls: {cert_file: certs/server.crt, key_file: /abs/server.key}
auth: {tokens: [abcdefghijklmnop, 0123456789abcdef], token_file: "", min_token_length: 16,
       public_health: false, public_reflection: true, max_failures_per_minute: 7}
insecure: true
max_sessions: 3
limits: {open_timeout_s: 2, idle_timeout_s: 30, max_sessions_per_peer: 2,
         max_sessions_per_token: 3, not_serving_when_full: true, max_image_pixels: 1000000,
         slow_reader: drop_oldest, slow_reader_timeout_s: 4}
client_overrides: {allowed_keys: [tracker.*, slam.max_features]}
max_message_bytes: 1048576
keepalive: {time_s: 20, timeout_s: 5, permit_without_calls: false}
queues: {frames: 4, imu_samples: 500, responses: 16}
lossless: true
allow_client_lossless: false
allow_predicted_poses: false
plugins:
  search_dirs: [plugins]
  use_env_path: false
  use_default_dir: true
  default_descriptor: akaze
  allow_client_choice: true
maps:
  dir: maps
  overrides:
    room: {renderer: keyframe, descriptor: sift}
estimator: {presets_dir: estimator, default_preset: ar_table}
calibrations:
  d455: {camchain: calib/cam.yaml, imu: calib/imu.yaml, camera: cam1}
shutdown_deadline_s: 2.5
log_level: debug
)";
  Result<ServerOptions> r = Parse(yaml, "/etc/nv");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const ServerOptions& o = *r;
  EXPECT_EQ(o.listen, "0.0.0.0:6000");
  EXPECT_EQ(o.tls.cert_file, "/etc/nv/certs/server.crt");  // relative to the config dir
  EXPECT_EQ(o.tls.key_file, "/abs/server.key");            // absolute kept
  EXPECT_EQ(o.auth.tokens, (std::vector<std::string>{"abcdefghijklmnop", "0123456789abcdef"}));
  EXPECT_FALSE(o.auth.public_health);
  EXPECT_TRUE(o.auth.public_reflection);
  EXPECT_EQ(o.auth.max_failures_per_minute, 7);
  EXPECT_TRUE(o.insecure);
  EXPECT_EQ(o.max_sessions, 3);
  EXPECT_DOUBLE_EQ(o.limits.open_timeout_s, 2);
  EXPECT_DOUBLE_EQ(o.limits.idle_timeout_s, 30);
  EXPECT_EQ(o.limits.max_sessions_per_peer, 2);
  EXPECT_EQ(o.limits.max_sessions_per_token, 3);
  EXPECT_TRUE(o.limits.not_serving_when_full);
  EXPECT_EQ(o.limits.max_image_pixels, 1000000);
  EXPECT_EQ(o.limits.slow_reader, "drop_oldest");
  EXPECT_DOUBLE_EQ(o.limits.slow_reader_timeout_s, 4);
  EXPECT_EQ(o.client_overrides.allowed_keys,
            (std::vector<std::string>{"tracker.*", "slam.max_features"}));
  EXPECT_EQ(o.max_message_bytes, 1048576);
  EXPECT_DOUBLE_EQ(o.keepalive.time_s, 20);
  EXPECT_DOUBLE_EQ(o.keepalive.timeout_s, 5);
  EXPECT_FALSE(o.keepalive.permit_without_calls);
  EXPECT_EQ(o.queues.frames, 4);
  EXPECT_EQ(o.queues.imu_samples, 500);
  EXPECT_EQ(o.queues.responses, 16);
  EXPECT_TRUE(o.lossless);
  EXPECT_FALSE(o.allow_client_lossless);
  EXPECT_FALSE(o.allow_predicted_poses);
  EXPECT_EQ(o.plugins.host.search_dirs, (std::vector<std::string>{"/etc/nv/plugins"}));
  EXPECT_FALSE(o.plugins.host.use_env_path);
  EXPECT_EQ(o.plugins.default_descriptor, "akaze");
  EXPECT_TRUE(o.plugins.allow_client_choice);
  EXPECT_EQ(o.maps.dir, "/etc/nv/maps");
  ASSERT_EQ(o.maps.overrides.count("room"), 1u);
  EXPECT_EQ(o.maps.overrides.at("room").renderer, "keyframe");
  EXPECT_EQ(o.maps.overrides.at("room").descriptor, "sift");
  EXPECT_EQ(o.estimator.presets_dir, "/etc/nv/estimator");
  EXPECT_EQ(o.estimator.default_preset, "ar_table");
  ASSERT_EQ(o.calibrations.count("d455"), 1u);
  EXPECT_EQ(o.calibrations.at("d455").camchain, "/etc/nv/calib/cam.yaml");
  EXPECT_EQ(o.calibrations.at("d455").camera, "cam1");
  EXPECT_DOUBLE_EQ(o.shutdown_deadline_s, 2.5);
  EXPECT_EQ(o.log_level, "debug");
}

TEST(ServerOptions, ErrorsNameTheKey) {
  ExpectError("listen: nonsense", "listen");
  ExpectError("listen: \"127.0.0.1:99999\"", "listen");
  ExpectError("max_sessions: 0", "max_sessions");
  ExpectError("max_sessions: many", "max_sessions");
  ExpectError("queues: {frames: 0}", "queues.frames");
  ExpectError("queues: {imu_samples: 3}", "queues.imu_samples");
  ExpectError("queues: {framez: 3}", "queues.framez");
  ExpectError("keepalive: {time_s: -1}", "keepalive.time_s");
  ExpectError("tls: {cert_file: a.pem}", "tls.key_file");
  ExpectError("auth: {tokens: [\"has space\"]}", "auth.tokens[0]");
  ExpectError("plugins: {search_dirs: [\"\"]}", "plugins.search_dirs");
  ExpectError("plugins: {default_descriptor: /x/y.so}", "plugins.default_descriptor");
  ExpectError("plugins: {bogus: 1}", "plugins.bogus");
  ExpectError("maps: {overrides: {room: {renderer: mesh}}}", "maps.overrides.room");
  ExpectError("maps: {dir: m, overrides: {room: {rendrer: mesh}}}", "maps.overrides.room.rendrer");
  ExpectError("estimator: {default_preset: ar_table}", "estimator.default_preset");
  ExpectError("calibrations: {d455: {imu: x.yaml}}", "calibrations.d455.camchain");
  ExpectError("shutdown_deadline_s: 0", "shutdown_deadline_s");
  ExpectError("log_level: loud", "log_level");
  ExpectError("unknown_top_level: 1", "unknown_top_level");
  ExpectError("listen: [1, 2]", "listen");
  // Issue 17.
  ExpectError("listen: \":50051\"", "the host is empty");
  ExpectError("listen: \"300.1.1.1:5\"", "not an IPv4 address");
  ExpectError("listen: \"bad host!:5\"", "not a host name");
  ExpectError("listen: \"0.0.0.0:50051\"", "insecure: true");
  ExpectError("auth: {tokens: [x]}", "auth.min_token_length is 16");
  ExpectError("auth: {min_token_length: 4}", "auth.min_token_length");
  ExpectError("auth: {max_failures_per_minute: 0}", "auth.max_failures_per_minute");
  ExpectError("limits: {open_timeout_s: 0}", "limits.open_timeout_s");
  ExpectError("limits: {idle_timeout_s: .inf}", "limits.idle_timeout_s");
  ExpectError("limits: {max_sessions_per_peer: 100}", "limits.max_sessions_per_peer");
  ExpectError("limits: {max_image_pixels: 0}", "limits.max_image_pixels");
  ExpectError("limits: {slow_reader: wait}", "limits.slow_reader");
  ExpectError("limits: {bogus: 1}", "limits.bogus");
  ExpectError("client_overrides: {allowed_keys: [\"tracker.*.x\"]}",
              "client_overrides.allowed_keys[0]");
  ExpectError("client_overrides: {allowed_keys: [\"Tracker\"]}",
              "client_overrides.allowed_keys[0]");
}

TEST(ServerOptions, ListenAddresses) {
  for (const char* ok : {"127.0.0.1:0", "0.0.0.0:50051", "localhost:1", "[::1]:5", "[::]:5",
                         "my-host.example:443"}) {
    EXPECT_TRUE(ParseListenAddress(ok).ok()) << ok;
  }
  EXPECT_TRUE(ParseListenAddress("127.0.0.2:9")->loopback());
  EXPECT_TRUE(ParseListenAddress("[::1]:9")->loopback());
  EXPECT_FALSE(ParseListenAddress("0.0.0.0:9")->loopback());
  EXPECT_EQ(ParseListenAddress("10.0.0.1:77")->port, 77);
}

TEST(ServerOptions, LoadFileAndTokens) {
  const std::string dir = testkit::MakeTempDir("server_options");
  {
    std::ofstream(dir + "/tokens.txt")
        << "# comment\n\n  token-1-abcdefghij  \ntoken-2-abcdefghij\n";
    std::ofstream(dir + "/server.yaml")
        << "auth: {tokens: [token-0-abcdefghij], token_file: tokens.txt}\n";
  }
  Result<ServerOptions> r = LoadServerOptions(dir + "/server.yaml");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->auth.token_file, dir + "/tokens.txt");
  Result<std::vector<std::string>> t = LoadTokens(r->auth);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(*t, (std::vector<std::string>{"token-0-abcdefghij", "token-1-abcdefghij",
                                          "token-2-abcdefghij"}));
  // A short token in the file is refused, naming the line.
  std::ofstream(dir + "/short.txt") << "# comment\nabc\n";
  AuthOptions a;
  a.token_file = dir + "/short.txt";
  Result<std::vector<std::string>> st = LoadTokens(a);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.status().message().find("short.txt:2"), std::string::npos) << st.status().message();
  EXPECT_NE(st.status().message().find("min_token_length"), std::string::npos);

  Result<ServerOptions> missing = LoadServerOptions(dir + "/nope.yaml");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

TEST(ServerResources, StartChecksNameTheKey) {
  const std::string dir = testkit::MakeTempDir("server_resources");
  auto prepare = [&](const std::string& yaml) {
    Result<ServerOptions> o = ParseServerOptions(yaml, "cfg.yaml", dir);
    EXPECT_TRUE(o.ok()) << o.status().ToString();
    return PrepareServerResources(*o);
  };
  auto expect_key = [&](const std::string& yaml, const std::string& key) {
    auto r = prepare(yaml);
    ASSERT_FALSE(r.ok()) << yaml;
    EXPECT_NE(r.status().message().find(key), std::string::npos) << r.status().message();
  };
  expect_key("auth: {token_file: missing.txt}", "auth.token_file");
  expect_key("tls: {cert_file: a.crt, key_file: a.key}", "tls.cert_file");
  expect_key("calibrations: {d455: {camchain: no.yaml, imu: no.yaml}}",
             "calibrations.d455.camchain");
  expect_key("estimator: {presets_dir: nodir}", "estimator.presets_dir");
  expect_key("maps: {dir: nomaps}", "maps.dir");
  std::filesystem::create_directories(dir + "/presets");
  expect_key("estimator: {presets_dir: presets, default_preset: nope}", "estimator.default_preset");
  { std::ofstream(dir + "/presets/bad.yaml") << "tracker: {num_features: -3}\n"; }
  expect_key("estimator: {presets_dir: presets, default_preset: bad}", "tracker.num_features");
  std::filesystem::create_directories(dir + "/maps");
  expect_key("maps: {dir: maps}\nplugins: {default_descriptor: no_such_descriptor}",
             "plugins.default_descriptor");
  auto ok = prepare(
      "estimator: {presets_dir: presets}\nmaps: {dir: maps}\nplugins: {default_descriptor: \"\"}");
  EXPECT_TRUE(ok.ok()) << ok.status().ToString();
}

}  // namespace
}  // namespace nerfvins::service
