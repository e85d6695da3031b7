#include "server/service/server_options.h"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::service {
namespace fs = std::filesystem;

namespace {

std::string Resolve(const std::string& base_dir, const std::string& path) {
  if (path.empty() || base_dir.empty()) return path;
  const fs::path p(path);
  if (p.is_absolute()) return path;
  return (fs::path(base_dir) / p).lexically_normal().string();
}

Status ParseNamedCalibration(YamlReader& r, NamedCalibration* c) {
  NV_RETURN_IF_ERROR(r.Get("camchain", &c->camchain));
  NV_RETURN_IF_ERROR(r.Get("imu", &c->imu));
  NV_RETURN_IF_ERROR(r.Get("camera", &c->camera));
  return r.Finish();
}

Status ParseMapOverride(YamlReader& r, MapOverride* o) {
  NV_RETURN_IF_ERROR(r.Get("renderer", &o->renderer));
  NV_RETURN_IF_ERROR(r.Get("descriptor", &o->descriptor));
  return r.Finish();
}

// Iterates a mapping of name -> sub-mapping.
template <typename T, typename Fn>
Status ParseNamedMap(const YAML::Node& node, const std::string& path, std::map<std::string, T>* out,
                     Fn&& parse_one) {
  if (!node.IsDefined() || node.IsNull()) return Status::Ok();
  if (!node.IsMap()) return InvalidArgumentError(path + ": expected a mapping of names");
  for (const auto& kv : node) {
    const std::string name = kv.first.Scalar();
    const std::string sub_path = path + "." + name;
    if (name.empty()) return InvalidArgumentError(path + ": empty name");
    YamlReader r(kv.second, sub_path);
    T value;
    NV_RETURN_IF_ERROR(parse_one(r, &value));
    (*out)[name] = value;
  }
  return Status::Ok();
}

Status ParsePlugins(YamlReader& root, PluginOptions* o) {
  YAML::Node node = root.Raw("plugins");
  if (!node.IsDefined() || node.IsNull()) return Status::Ok();
  if (!node.IsMap()) return InvalidArgumentError("plugins: expected a mapping");
  // Our own keys; the rest are the plugin host's (PluginHostOptionsFromYaml).
  YAML::Node ours(YAML::NodeType::Map);
  YAML::Node host(YAML::NodeType::Map);
  for (const auto& kv : node) {
    const std::string key = kv.first.Scalar();
    if (key == "default_descriptor" || key == "allow_client_choice") {
      ours[key] = kv.second;
    } else {
      host[key] = kv.second;
    }
  }
  YamlReader r(ours, "plugins");
  NV_RETURN_IF_ERROR(r.Get("default_descriptor", &o->default_descriptor));
  NV_RETURN_IF_ERROR(r.Get("allow_client_choice", &o->allow_client_choice));
  NV_RETURN_IF_ERROR(r.Finish());
  Result<PluginHostOptions> h = PluginHostOptionsFromYaml(host, "plugins");
  if (!h.ok()) return h.status();
  o->host = *h;
  return Status::Ok();
}

bool IsIpv4(const std::string& h) {
  int parts = 0;
  size_t i = 0;
  while (i <= h.size()) {
    size_t j = h.find('.', i);
    if (j == std::string::npos) j = h.size();
    const std::string part = h.substr(i, j - i);
    if (part.empty() || part.size() > 3 ||
        part.find_first_not_of("0123456789") != std::string::npos)
      return false;
    if (std::stoi(part) > 255) return false;
    ++parts;
    i = j + 1;
  }
  return parts == 4;
}

bool IsHostName(const std::string& h) {
  if (h.empty() || h.size() > 253) return false;
  for (char c : h) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '.')) return false;
  }
  return h.front() != '-' && h.front() != '.';
}

}  // namespace

std::vector<std::string> ClientOverrideOptions::DefaultAllowedOverrideKeys() {
  // Keys whose every valid value costs at most a bounded amount of work: the
  // feature budget (bounded by Validate), noise levels and multipliers.
  return {"tracker.num_features",
          "tracker.fast_threshold",
          "tracker.min_pixel_distance",
          "tracker.histogram",
          "msckf.pixel_sigma",
          "slam.max_features",
          "slam.pixel_sigma",
          "propagator.gyro_noise_multiplier",
          "propagator.accel_noise_multiplier",
          "propagator.gyro_walk_multiplier",
          "propagator.accel_walk_multiplier",
          "zupt.enabled"};
}

bool ListenAddress::loopback() const {
  return host == "localhost" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

Result<ListenAddress> ParseListenAddress(const std::string& listen) {
  auto bad = [&](const std::string& why) {
    return InvalidArgumentError("listen must be host:port (" + why + "), got '" + listen + "'");
  };
  if (listen.empty()) return InvalidArgumentError("listen must not be empty (host:port)");
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon + 1 >= listen.size()) return bad("no port");
  ListenAddress a;
  a.host = listen.substr(0, colon);
  const std::string port = listen.substr(colon + 1);
  if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5 ||
      std::stoi(port) > 65535)
    return bad("the port must be a number in [0, 65535]");
  a.port = std::stoi(port);
  if (a.host.empty())
    return bad("the host is empty: name one, e.g. 127.0.0.1, or 0.0.0.0 for every interface");
  if (a.host.front() == '[') {
    if (a.host.back() != ']' || a.host.size() < 3 ||
        a.host.find_first_not_of("0123456789abcdefABCDEF:.", 1) != a.host.size() - 1)
      return bad("a bracketed IPv6 address must look like [::1]");
  } else if (a.host.find_first_not_of("0123456789.") == std::string::npos) {
    if (!IsIpv4(a.host)) return bad("'" + a.host + "' is not an IPv4 address");
  } else if (!IsHostName(a.host)) {
    return bad("'" + a.host + "' is not a host name");
  }
  return a;
}

Status CheckLogLevel(const std::string& level, const std::string& key) {
  static const char* kLevels[] = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  for (const char* l : kLevels)
    if (level == l) return Status::Ok();
  return InvalidArgumentError(
      key + " must be one of trace, debug, info, warn, error, critical, off; got '" + level + "'");
}

Status ServerOptions::Validate() const {
  auto bad = [](const std::string& key, const std::string& rule, const std::string& got) {
    return InvalidArgumentError(key + " " + rule + ", got " + got);
  };
  Result<ListenAddress> addr = ParseListenAddress(listen);
  if (!addr.ok()) return addr.status();
  if (tls.cert_file.empty() != tls.key_file.empty())
    return InvalidArgumentError(
        "tls.cert_file and tls.key_file must be given together (got " +
        std::string(tls.cert_file.empty() ? "tls.key_file" : "tls.cert_file") + " only)");
  if (!tls.enabled() && !insecure && !addr->loopback())
    return InvalidArgumentError(
        "listen '" + listen +
        "' is not a loopback address and tls is not configured: set tls.cert_file and "
        "tls.key_file, or `insecure: true` to accept plaintext (tokens and poses in the clear)");
  if (auth.min_token_length < 8 || auth.min_token_length > 4096)
    return bad("auth.min_token_length", "must be in [8, 4096]",
               std::to_string(auth.min_token_length));
  for (size_t i = 0; i < auth.tokens.size(); ++i) {
    const std::string& t = auth.tokens[i];
    if (t.empty() || t.find_first_of(" \t\r\n") != std::string::npos)
      return InvalidArgumentError("auth.tokens[" + std::to_string(i) +
                                  "] must be non-empty and contain no whitespace");
    if (static_cast<int>(t.size()) < auth.min_token_length)
      return InvalidArgumentError(
          "auth.tokens[" + std::to_string(i) + "] has " + std::to_string(t.size()) +
          " characters; auth.min_token_length is " + std::to_string(auth.min_token_length) +
          " (make one with `openssl rand -hex 32`)");
  }
  if (auth.max_failures_per_minute < 1 || auth.max_failures_per_minute > 100000)
    return bad("auth.max_failures_per_minute", "must be in [1, 100000]",
               std::to_string(auth.max_failures_per_minute));
  if (max_sessions < 1 || max_sessions > 4096)
    return bad("max_sessions", "must be in [1, 4096]", std::to_string(max_sessions));
  {
    const LimitOptions& l = limits;
    auto in = [&](double v, double lo, double hi) { return std::isfinite(v) && v > lo && v <= hi; };
    if (!in(l.open_timeout_s, 0, 3600))
      return bad("limits.open_timeout_s", "must be in (0, 3600]", std::to_string(l.open_timeout_s));
    if (!in(l.idle_timeout_s, 0, 86400))
      return bad("limits.idle_timeout_s", "must be in (0, 86400]",
                 std::to_string(l.idle_timeout_s));
    if (l.max_sessions_per_peer < 0 || l.max_sessions_per_peer > max_sessions)
      return bad("limits.max_sessions_per_peer", "must be 0 (no cap) or in [1, max_sessions]",
                 std::to_string(l.max_sessions_per_peer));
    if (l.max_sessions_per_token < 0 || l.max_sessions_per_token > max_sessions)
      return bad("limits.max_sessions_per_token", "must be 0 (no cap) or in [1, max_sessions]",
                 std::to_string(l.max_sessions_per_token));
    if (l.max_image_pixels < 1 || l.max_image_pixels > (int64_t{1} << 28))
      return bad("limits.max_image_pixels", "must be in [1, 268435456]",
                 std::to_string(l.max_image_pixels));
    if (l.slow_reader != "end" && l.slow_reader != "drop_oldest")
      return bad("limits.slow_reader", "must be end or drop_oldest", "'" + l.slow_reader + "'");
    if (!in(l.slow_reader_timeout_s, 0, 3600))
      return bad("limits.slow_reader_timeout_s", "must be in (0, 3600]",
                 std::to_string(l.slow_reader_timeout_s));
  }
  for (size_t i = 0; i < client_overrides.allowed_keys.size(); ++i) {
    const std::string& k = client_overrides.allowed_keys[i];
    const std::string key = "client_overrides.allowed_keys[" + std::to_string(i) + "]";
    if (k.empty() ||
        k.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_.*") != std::string::npos)
      return bad(key, "must be a key path like tracker.num_features, tracker.* or *",
                 "'" + k + "'");
    const size_t star = k.find('*');
    if (star != std::string::npos && (star + 1 != k.size() || (star > 0 && k[star - 1] != '.')))
      return bad(key, "may end in .* (a whole section) or be * (every key)", "'" + k + "'");
  }
  if (max_message_bytes < 4096 || max_message_bytes > (1 << 30))
    return bad("max_message_bytes", "must be in [4096, 1073741824]",
               std::to_string(max_message_bytes));
  if (!(keepalive.time_s > 0) || !std::isfinite(keepalive.time_s))
    return bad("keepalive.time_s", "must be > 0", std::to_string(keepalive.time_s));
  if (!(keepalive.timeout_s > 0) || !std::isfinite(keepalive.timeout_s))
    return bad("keepalive.timeout_s", "must be > 0", std::to_string(keepalive.timeout_s));
  if (queues.frames < 1 || queues.frames > 1000)
    return bad("queues.frames", "must be in [1, 1000]", std::to_string(queues.frames));
  if (queues.imu_samples < 16 || queues.imu_samples > 10'000'000)
    return bad("queues.imu_samples", "must be in [16, 10000000]",
               std::to_string(queues.imu_samples));
  if (queues.responses < 4 || queues.responses > 100000)
    return bad("queues.responses", "must be in [4, 100000]", std::to_string(queues.responses));
  {
    Status s = plugins.host.Validate();
    if (!s.ok()) return s;
  }
  if (plugins.default_descriptor.find('/') != std::string::npos)
    return bad("plugins.default_descriptor", "must be a plugin short name (no '/')",
               "'" + plugins.default_descriptor + "'");
  for (const auto& [id, o] : maps.overrides) {
    if (maps.dir.empty())
      return InvalidArgumentError("maps.overrides." + id + " is set but maps.dir is empty");
    (void)o;
  }
  if (estimator.presets_dir.empty() && !estimator.default_preset.empty())
    return InvalidArgumentError("estimator.default_preset '" + estimator.default_preset +
                                "' needs estimator.presets_dir");
  if (estimator.default_preset.find('/') != std::string::npos)
    return bad("estimator.default_preset", "must be a preset name (no '/')",
               "'" + estimator.default_preset + "'");
  for (const auto& [name, c] : calibrations) {
    if (c.camchain.empty())
      return InvalidArgumentError("calibrations." + name + ".camchain must be set");
    if (c.imu.empty()) return InvalidArgumentError("calibrations." + name + ".imu must be set");
    if (c.camera.empty())
      return InvalidArgumentError("calibrations." + name + ".camera must not be empty");
  }
  if (!(shutdown_deadline_s > 0) || !std::isfinite(shutdown_deadline_s) ||
      shutdown_deadline_s > 3600)
    return bad("shutdown_deadline_s", "must be in (0, 3600]", std::to_string(shutdown_deadline_s));
  return CheckLogLevel(log_level, "log_level");
}

Result<ServerOptions> ParseServerOptions(const std::string& yaml_text, const std::string& origin,
                                         const std::string& base_dir) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(yaml_text, origin));
  ServerOptions o;
  auto with_origin = [&](const Status& s) { return s.WithContext(origin); };
  auto parse = [&]() -> Status {
    YamlReader r(root, "");
    NV_RETURN_IF_ERROR(r.Get("listen", &o.listen));
    YamlReader tls, auth, keepalive, queues, maps, est;
    NV_RETURN_IF_ERROR(r.Child("tls", &tls));
    NV_RETURN_IF_ERROR(tls.Get("cert_file", &o.tls.cert_file));
    NV_RETURN_IF_ERROR(tls.Get("key_file", &o.tls.key_file));
    NV_RETURN_IF_ERROR(tls.Finish());
    NV_RETURN_IF_ERROR(r.Child("auth", &auth));
    NV_RETURN_IF_ERROR(auth.Get("tokens", &o.auth.tokens));
    NV_RETURN_IF_ERROR(auth.Get("token_file", &o.auth.token_file));
    NV_RETURN_IF_ERROR(auth.Get("min_token_length", &o.auth.min_token_length));
    NV_RETURN_IF_ERROR(auth.Get("public_health", &o.auth.public_health));
    NV_RETURN_IF_ERROR(auth.Get("public_reflection", &o.auth.public_reflection));
    NV_RETURN_IF_ERROR(auth.Get("max_failures_per_minute", &o.auth.max_failures_per_minute));
    NV_RETURN_IF_ERROR(auth.Finish());
    NV_RETURN_IF_ERROR(r.Get("insecure", &o.insecure));
    YamlReader limits, overrides;
    NV_RETURN_IF_ERROR(r.Child("limits", &limits));
    NV_RETURN_IF_ERROR(limits.Get("open_timeout_s", &o.limits.open_timeout_s));
    NV_RETURN_IF_ERROR(limits.Get("idle_timeout_s", &o.limits.idle_timeout_s));
    NV_RETURN_IF_ERROR(limits.Get("max_sessions_per_peer", &o.limits.max_sessions_per_peer));
    NV_RETURN_IF_ERROR(limits.Get("max_sessions_per_token", &o.limits.max_sessions_per_token));
    NV_RETURN_IF_ERROR(limits.Get("not_serving_when_full", &o.limits.not_serving_when_full));
    NV_RETURN_IF_ERROR(limits.Get("max_image_pixels", &o.limits.max_image_pixels));
    NV_RETURN_IF_ERROR(limits.Get("slow_reader", &o.limits.slow_reader));
    NV_RETURN_IF_ERROR(limits.Get("slow_reader_timeout_s", &o.limits.slow_reader_timeout_s));
    NV_RETURN_IF_ERROR(limits.Finish());
    NV_RETURN_IF_ERROR(r.Child("client_overrides", &overrides));
    NV_RETURN_IF_ERROR(overrides.Get("allowed_keys", &o.client_overrides.allowed_keys));
    NV_RETURN_IF_ERROR(overrides.Finish());
    NV_RETURN_IF_ERROR(r.Get("max_sessions", &o.max_sessions));
    NV_RETURN_IF_ERROR(r.Get("max_message_bytes", &o.max_message_bytes));
    NV_RETURN_IF_ERROR(r.Child("keepalive", &keepalive));
    NV_RETURN_IF_ERROR(keepalive.Get("time_s", &o.keepalive.time_s));
    NV_RETURN_IF_ERROR(keepalive.Get("timeout_s", &o.keepalive.timeout_s));
    NV_RETURN_IF_ERROR(keepalive.Get("permit_without_calls", &o.keepalive.permit_without_calls));
    NV_RETURN_IF_ERROR(keepalive.Finish());
    NV_RETURN_IF_ERROR(r.Child("queues", &queues));
    NV_RETURN_IF_ERROR(queues.Get("frames", &o.queues.frames));
    NV_RETURN_IF_ERROR(queues.Get("imu_samples", &o.queues.imu_samples));
    NV_RETURN_IF_ERROR(queues.Get("responses", &o.queues.responses));
    NV_RETURN_IF_ERROR(queues.Finish());
    NV_RETURN_IF_ERROR(r.Get("lossless", &o.lossless));
    NV_RETURN_IF_ERROR(r.Get("allow_client_lossless", &o.allow_client_lossless));
    NV_RETURN_IF_ERROR(r.Get("allow_predicted_poses", &o.allow_predicted_poses));
    NV_RETURN_IF_ERROR(ParsePlugins(r, &o.plugins));
    NV_RETURN_IF_ERROR(r.Child("maps", &maps));
    NV_RETURN_IF_ERROR(maps.Get("dir", &o.maps.dir));
    NV_RETURN_IF_ERROR(ParseNamedMap(maps.Raw("overrides"), "maps.overrides", &o.maps.overrides,
                                     ParseMapOverride));
    NV_RETURN_IF_ERROR(maps.Finish());
    NV_RETURN_IF_ERROR(r.Child("estimator", &est));
    NV_RETURN_IF_ERROR(est.Get("presets_dir", &o.estimator.presets_dir));
    NV_RETURN_IF_ERROR(est.Get("default_preset", &o.estimator.default_preset));
    NV_RETURN_IF_ERROR(est.Finish());
    NV_RETURN_IF_ERROR(ParseNamedMap(r.Raw("calibrations"), "calibrations", &o.calibrations,
                                     ParseNamedCalibration));
    NV_RETURN_IF_ERROR(r.Get("shutdown_deadline_s", &o.shutdown_deadline_s));
    NV_RETURN_IF_ERROR(r.Get("log_level", &o.log_level));
    return r.Finish();
  };
  Status s = parse();
  if (!s.ok()) return with_origin(s);
  // Paths relative to the config file.
  o.tls.cert_file = Resolve(base_dir, o.tls.cert_file);
  o.tls.key_file = Resolve(base_dir, o.tls.key_file);
  o.auth.token_file = Resolve(base_dir, o.auth.token_file);
  for (std::string& d : o.plugins.host.search_dirs) d = Resolve(base_dir, d);
  o.maps.dir = Resolve(base_dir, o.maps.dir);
  o.estimator.presets_dir = Resolve(base_dir, o.estimator.presets_dir);
  for (auto& [name, c] : o.calibrations) {
    c.camchain = Resolve(base_dir, c.camchain);
    c.imu = Resolve(base_dir, c.imu);
  }
  s = o.Validate();
  if (!s.ok()) return with_origin(s);
  return o;
}

Result<ServerOptions> LoadServerOptions(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open server config '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string base = fs::absolute(fs::path(path)).parent_path().string();
  return ParseServerOptions(ss.str(), path, base);
}

Result<std::vector<std::string>> LoadTokens(const AuthOptions& auth) {
  std::vector<std::string> tokens = auth.tokens;
  if (auth.token_file.empty()) return tokens;
  std::ifstream in(auth.token_file);
  if (!in) return NotFoundError("auth.token_file: cannot open '" + auth.token_file + "'");
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    const size_t e = line.find_last_not_of(" \t\r");
    const std::string token = line.substr(b, e - b + 1);
    if (token.find_first_of(" \t") != std::string::npos)
      return InvalidArgumentError("auth.token_file: " + auth.token_file + ":" +
                                  std::to_string(line_no) +
                                  ": a token must not contain whitespace");
    if (static_cast<int>(token.size()) < auth.min_token_length)
      return InvalidArgumentError(
          "auth.token_file: " + auth.token_file + ":" + std::to_string(line_no) +
          ": the token has " + std::to_string(token.size()) +
          " characters; auth.min_token_length is " + std::to_string(auth.min_token_length) +
          " (make one with `openssl rand -hex 32`)");
    tokens.push_back(token);
  }
  if (tokens.empty())
    return InvalidArgumentError("auth.token_file: " + auth.token_file +
                                " holds no token (remove the key to disable auth)");
  return tokens;
}

}  // namespace nerfvins::service
