#include "server/service/session_factory.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "nerfvins/sdk/yaml_reader.h"
#include "server/sensor/io.h"
#include "server/service/override_policy.h"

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

void MergeInto(YAML::Node base, const YAML::Node& over) {
  for (const auto& kv : over) {
    const std::string key = kv.first.Scalar();
    YAML::Node b = base[key];
    if (kv.second.IsMap() && b.IsDefined() && b.IsMap()) {
      MergeInto(b, kv.second);
    } else {
      base[key] = kv.second;
    }
  }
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

Result<estimator::EstimatorOptions> MergeEstimatorOverrides(const estimator::EstimatorOptions& base,
                                                            const std::string& overrides_yaml,
                                                            const std::string& origin) {
  NV_ASSIGN_OR_RETURN(YAML::Node over, YamlReader::ParseString(overrides_yaml, origin));
  if (over.IsNull() || !over.IsDefined()) return base;
  if (!over.IsMap())
    return InvalidArgumentError(origin + ": expected a YAML mapping of estimator options");
  NV_ASSIGN_OR_RETURN(YAML::Node merged,
                      YamlReader::ParseString(estimator::EstimatorOptionsToYaml(base), "<preset>"));
  MergeInto(merged, over);
  YAML::Emitter e;
  e << merged;
  Result<estimator::EstimatorOptions> o =
      estimator::LoadEstimatorOptionsFromString(std::string(e.c_str()) + "\n", origin);
  if (!o.ok()) return InvalidArgumentError(o.status().message());
  return o;
}

Result<SessionSetup> ResolveSessionOpen(const ServerResources& res, const pb::SessionOpen& open) {
  const ServerOptions& opt = res.options;
  SessionSetup setup;
  setup.client_name = open.client_name().substr(0, 200);
  setup.lossless = opt.lossless || (opt.allow_client_lossless && open.lossless());
  setup.send_predicted_poses = opt.allow_predicted_poses && open.send_predicted_poses();

  // ---- calibration ------------------------------------------------------------
  PipelineConfig& pc = setup.pipeline;
  switch (open.calibration_source_case()) {
    case pb::SessionOpen::kCalibration: {
      NV_ASSIGN_OR_RETURN(pc.calibration,
                          FromProto(open.calibration().camera(), "open.calibration.camera"));
      NV_ASSIGN_OR_RETURN(pc.imu_noise,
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
      pc.calibration = it->second.camera;
      pc.imu_noise = it->second.imu;
      break;
    }
    default:
      return InvalidArgumentError(
          "open: a calibration is required (open.calibration or open.calibration_name)");
  }

  // ---- estimator options --------------------------------------------------------
  setup.preset = open.preset().empty() ? opt.estimator.default_preset : open.preset();
  {
    estimator::LocalizerOptions preset = res.default_options;
    if (!open.preset().empty()) {
      NV_ASSIGN_OR_RETURN(preset, LoadPreset(res, open.preset()));
    }
    pc.estimator = preset.estimator;
    pc.map_updater = preset.map;
  }
  if (!open.estimator_overrides_yaml().empty()) {
    // The server's policy: allowed keys, then the options' ranges (override_policy.h).
    NV_ASSIGN_OR_RETURN(
        pc.estimator, ApplyClientOverrides(pc.estimator, open.estimator_overrides_yaml(),
                                           opt.client_overrides, "open.estimator_overrides_yaml"));
  }

  // ---- initial state ------------------------------------------------------------
  if (open.has_initial_state()) {
    NV_ASSIGN_OR_RETURN(InitialStateValue init,
                        FromProto(open.initial_state(), "open.initial_state"));
    pc.initial_state = init;
  } else if (open.initial_state_in_map()) {
    return InvalidArgumentError(
        "open.initial_state_in_map is set but open.initial_state is absent");
  }

  // ---- map ------------------------------------------------------------------------
  if (open.map_id().empty()) return setup;
  if (!open.has_t_map_world() && !open.initial_state_in_map())
    return InvalidArgumentError(
        "map session '" + open.map_id() +
        "' needs open.T_map_world or open.initial_state (in map coordinates) "
        "with open.initial_state_in_map");
  if (open.has_t_map_world() && open.initial_state_in_map())
    return InvalidArgumentError(
        "open.T_map_world and open.initial_state_in_map exclude each other");
  auto ctx = std::make_unique<MapSessionContext>();
  NV_ASSIGN_OR_RETURN(ctx->map, res.maps->Find(open.map_id()));
  if (open.has_t_map_world()) {
    NV_ASSIGN_OR_RETURN(ctx->T_map_world, FromProto(open.t_map_world(), "open.T_map_world"));
  } else {
    ctx->T_map_world = Sim3d::Identity();  // world := map
  }
  std::string renderer = ctx->map.renderer;
  std::string descriptor = ctx->map.descriptor;
  if (opt.plugins.allow_client_choice) {
    if (!open.plugins().renderer_plugin().empty()) renderer = open.plugins().renderer_plugin();
    if (!open.plugins().descriptor_plugin().empty())
      descriptor = open.plugins().descriptor_plugin();
  }
  for (const std::string* n : {&renderer, &descriptor}) {
    if (n->find('/') != std::string::npos)
      return InvalidArgumentError("plugin names are short names, not paths: '" + *n + "'");
  }
  Result<std::unique_ptr<PluginRenderer>> r = res.plugin_host->CreateRenderer(renderer);
  if (!r.ok()) return r.status().WithContext("map '" + open.map_id() + "'");
  NV_RETURN_IF_ERROR((*r)->LoadMap(ctx->map.dir).WithContext("map '" + open.map_id() + "'"));
  if (descriptor.empty())
    return InvalidArgumentError(
        "map session '" + open.map_id() +
        "' has no descriptor plugin (the server sets no default; choose one in "
        "open.plugins.descriptor_plugin where allowed)");
  // The preset's descriptor configuration applies to the preset's descriptor.
  const std::string descriptor_config =
      descriptor == pc.map_updater.descriptor ? pc.map_updater.descriptor_config : std::string();
  pc.map_updater.descriptor = descriptor;
  Result<std::unique_ptr<PluginDescriptorExtractor>> d =
      res.plugin_host->CreateDescriptor(descriptor, descriptor_config);
  if (!d.ok()) return d.status().WithContext("map '" + open.map_id() + "'");
  ctx->renderer = std::move(*r);
  ctx->descriptor = std::move(*d);
  setup.map_id = open.map_id();
  setup.renderer_plugin = renderer;
  setup.descriptor_plugin = descriptor;
  pc.map = std::move(ctx);
  return setup;
}

}  // namespace nerfvins::service
