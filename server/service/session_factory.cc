#include "server/service/session_factory.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "server/sensor/io.h"
#include "server/service/override_policy.h"
#include "server/session/session_opener.h"

namespace nerfvins::service {
namespace fs = std::filesystem;
namespace pb = ::nerfvins::v1;

namespace {

Status CheckReadable(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  if (!in) return NotFoundError(key + ": cannot read '" + path + "'");
  return Status::Ok();
}

bool ValidName(const std::string& name) {
  if (name.empty() || name.size() > 128) return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      return false;
  }
  return name != "." && name != ".." && name.find("..") == std::string::npos;
}

std::vector<std::string> PresetNames(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& de : fs::directory_iterator(dir, ec)) {
    if (de.path().extension() == ".yaml") names.push_back(de.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

Status CheckPlugin(const PluginHost& host, PluginKind kind, const std::string& name,
                   const std::string& key) {
  if (name.empty()) return Status::Ok();
  Result<std::string> p = host.Find(kind, name);
  if (!p.ok()) return p.status().WithContext(key);
  return Status::Ok();
}

}  // namespace

Result<std::shared_ptr<const ServerResources>> PrepareServerResources(
    const ServerOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  auto res = std::make_shared<ServerResources>();
  res->options = options;
  NV_ASSIGN_OR_RETURN(res->tokens, LoadTokens(options.auth));
  if (options.tls.enabled()) {
    NV_RETURN_IF_ERROR(CheckReadable(options.tls.cert_file, "tls.cert_file"));
    NV_RETURN_IF_ERROR(CheckReadable(options.tls.key_file, "tls.key_file"));
  }
  for (const auto& [name, c] : options.calibrations) {
    const std::string key = "calibrations." + name;
    Result<CameraCalibration> cam = ReadKalibrCamchain(c.camchain, c.camera);
    if (!cam.ok()) return cam.status().WithContext(key + ".camchain");
    Result<ImuNoise> imu = ReadKalibrImu(c.imu);
    if (!imu.ok()) return imu.status().WithContext(key + ".imu");
    res->calibrations[name] = SensorCalibrationValue{*cam, *imu};
  }
  std::error_code ec;
  if (!options.estimator.presets_dir.empty() &&
      !fs::is_directory(options.estimator.presets_dir, ec))
    return NotFoundError("estimator.presets_dir: '" + options.estimator.presets_dir +
                         "' is not a directory");
  Result<PluginHost> host = PluginHost::Create(options.plugins.host);
  if (!host.ok()) return host.status().WithContext("plugins");
  res->plugin_host = std::make_unique<PluginHost>(std::move(*host));
  res->maps = std::make_unique<MapCatalog>(options.maps, options.plugins.default_descriptor,
                                           /*list_ids_in_errors=*/!res->tokens.empty());
  if (!options.estimator.default_preset.empty()) {
    Result<estimator::LocalizerOptions> p = LoadPreset(*res, options.estimator.default_preset);
    if (!p.ok()) return p.status().WithContext("estimator.default_preset");
    res->default_options = *p;
  }
  if (!options.maps.dir.empty()) {
    if (!fs::is_directory(options.maps.dir, ec))
      return NotFoundError("maps.dir: '" + options.maps.dir + "' is not a directory");
    NV_RETURN_IF_ERROR(CheckPlugin(*res->plugin_host, PluginKind::kDescriptor,
                                   options.plugins.default_descriptor,
                                   "plugins.default_descriptor"));
    for (const auto& [id, o] : options.maps.overrides) {
      NV_RETURN_IF_ERROR(CheckPlugin(*res->plugin_host, PluginKind::kRenderer, o.renderer,
                                     "maps.overrides." + id + ".renderer"));
      NV_RETURN_IF_ERROR(CheckPlugin(*res->plugin_host, PluginKind::kDescriptor, o.descriptor,
                                     "maps.overrides." + id + ".descriptor"));
    }
  }
  return std::shared_ptr<const ServerResources>(std::move(res));
}

Result<estimator::LocalizerOptions> LoadPreset(const ServerResources& res,
                                               const std::string& name) {
  if (!ValidName(name))
    return InvalidArgumentError("preset name '" + name +
                                "' is not valid (letters, digits, '_', '-', '.'; no path)");
  const std::string& dir = res.options.estimator.presets_dir;
  if (dir.empty())
    return NotFoundError("unknown estimator preset '" + name +
                         "': this server has no presets (estimator.presets_dir is not set)");
  const std::string path = (fs::path(dir) / (name + ".yaml")).string();
  std::error_code ec;
  // No server paths in client messages; the list of presets only where
  // every caller is authenticated (auth on).
  if (!fs::is_regular_file(path, ec))
    return NotFoundError(
        "unknown estimator preset '" + name + "'" +
        (res.tokens.empty() ? std::string() : " (presets: " + Join(PresetNames(dir)) + ")"));
  Result<estimator::LocalizerOptions> o = estimator::LoadLocalizerOptions(path);
  if (!o.ok()) {
    // A broken preset file is the server's problem, not the client's.
    return InternalError("estimator preset '" + name + "': " + o.status().message());
  }
  return o;
}

Result<SessionSetup> ResolveSessionOpen(const ServerResources& res, const pb::SessionOpen& open) {
  const ServerOptions& opt = res.options;
  SessionSetup setup;
  setup.client_name = open.client_name().substr(0, 200);
  setup.lossless = opt.lossless || (opt.allow_client_lossless && open.lossless());
  setup.send_predicted_poses = opt.allow_predicted_poses && open.send_predicted_poses();

  // ---- calibration ------------------------------------------------------------
  session::SessionRequest req;
  switch (open.calibration_source_case()) {
    case pb::SessionOpen::kCalibration: {
      NV_ASSIGN_OR_RETURN(req.calibration,
                          FromProto(open.calibration().camera(), "open.calibration.camera"));
      NV_ASSIGN_OR_RETURN(req.imu_noise,
                          FromProto(open.calibration().imu(), "open.calibration.imu"));
      break;
    }
    case pb::SessionOpen::kCalibrationName: {
      auto it = res.calibrations.find(open.calibration_name());
      if (it == res.calibrations.end()) {
        std::vector<std::string> names;
        for (const auto& [n, c] : res.calibrations) names.push_back(n);
        return NotFoundError("unknown calibration name '" + open.calibration_name() + "'" +
                             (res.tokens.empty()
                                  ? std::string()
                                  : " (server calibrations: " +
                                        (names.empty() ? std::string("none") : Join(names)) + ")"));
      }
      req.calibration = it->second.camera;
      req.imu_noise = it->second.imu;
      break;
    }
    default:
      return InvalidArgumentError(
          "open: a calibration is required (open.calibration or open.calibration_name)");
  }

  {
    // Before anything is sized by the camera (the tracker's grid, the map
    // worker's buffers): a camera above the server's cap is refused here.
    const Camera& cam = req.calibration.camera;
    const int64_t pixels = static_cast<int64_t>(cam.width()) * cam.height();
    if (pixels > opt.limits.max_image_pixels)
      return InvalidArgumentError("open.calibration: the camera is " + std::to_string(cam.width()) +
                                  "x" + std::to_string(cam.height()) + " = " +
                                  std::to_string(pixels) +
                                  " pixels, above this server's limits.max_image_pixels = " +
                                  std::to_string(opt.limits.max_image_pixels));
  }

  // ---- estimator options --------------------------------------------------------
  setup.preset = open.preset().empty() ? opt.estimator.default_preset : open.preset();
  req.options = res.default_options;
  if (!open.preset().empty()) {
    NV_ASSIGN_OR_RETURN(req.options, LoadPreset(res, open.preset()));
  }
  if (!open.estimator_overrides_yaml().empty()) {
    // The server's policy: allowed keys, then the options' ranges (override_policy.h).
    NV_ASSIGN_OR_RETURN(
        req.options.estimator,
        ApplyClientOverrides(req.options.estimator, open.estimator_overrides_yaml(),
                             opt.client_overrides, "open.estimator_overrides_yaml"));
  }

  // ---- initial state ------------------------------------------------------------
  if (open.has_initial_state()) {
    NV_ASSIGN_OR_RETURN(InitialStateValue v, FromProto(open.initial_state(), "open.initial_state"));
    session::SessionInitialState init;
    init.t_imu_ns = v.t_ns;
    init.origin = "open.initial_state";
    init.x.R_world_imu = v.T_world_imu.R();
    init.x.p_world_imu = v.T_world_imu.p();
    init.x.v_world_imu = v.v_world_imu;
    init.x.bias_gyro = v.bias_gyro;
    init.x.bias_accel = v.bias_accel;
    if (v.sigmas.size() == 15) {
      estimator::Mat15 P = estimator::Mat15::Zero();
      for (int i = 0; i < 15; ++i) P(i, i) = v.sigmas[i] * v.sigmas[i];
      init.covariance = P;
    }
    req.initial_state = init;
  } else if (open.initial_state_in_map()) {
    return InvalidArgumentError(
        "open.initial_state_in_map is set but open.initial_state is absent");
  }

  // ---- map ------------------------------------------------------------------------
  if (!open.map_id().empty()) {
    if (!open.has_t_map_world() && !open.initial_state_in_map())
      return InvalidArgumentError(
          "map session '" + open.map_id() +
          "' needs open.T_map_world or open.initial_state (in map coordinates) "
          "with open.initial_state_in_map");
    if (open.has_t_map_world() && open.initial_state_in_map())
      return InvalidArgumentError(
          "open.T_map_world and open.initial_state_in_map exclude each other");
    NV_ASSIGN_OR_RETURN(MapEntry entry, res.maps->Find(open.map_id()));
    if (open.has_t_map_world()) {
      NV_ASSIGN_OR_RETURN(req.T_map_world, FromProto(open.t_map_world(), "open.T_map_world"));
    } else {
      req.T_map_world = Sim3d::Identity();  // world := map
    }
    session::MapSource map;
    map.dir = entry.dir;
    map.name = entry.id;
    map.renderer = entry.renderer;      // map.yaml, or maps.overrides.<id>.renderer
    map.descriptor = entry.descriptor;  // maps.overrides.<id>.descriptor, else the default
    req.map = map;
    if (opt.plugins.allow_client_choice) {
      req.plugins.renderer = open.plugins().renderer_plugin();
      req.plugins.descriptor = open.plugins().descriptor_plugin();
    }
    req.short_plugin_names_only = true;
  }

  NV_ASSIGN_OR_RETURN(session::OpenedSession opened, session::OpenSession(req, *res.plugin_host));
  setup.pipeline.localizer = std::move(opened.localizer);
  if (opened.plugins) {
    setup.map_id = open.map_id();
    setup.renderer_plugin = opened.plugins->renderer;
    setup.descriptor_plugin = opened.plugins->descriptor;
  }
  return setup;
}

}  // namespace nerfvins::service
