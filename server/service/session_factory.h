// Server resources prepared once at start, and the resolution of a
// SessionOpen message into everything a session needs (calibration, estimator
// options, initial state, map + plugin instances).
//
// PrepareServerResources checks what the config names, so a bad config stops
// the server at start with the key named:
//   auth.token_file      readable, at least one token
//   tls.cert_file/key_file readable
//   calibrations.<n>.*   Kalibr files that load (camchain camera, imu)
//   estimator.presets_dir a directory; estimator.default_preset loads
//   maps.dir             a directory; with maps, plugins.default_descriptor and
//                        every maps.overrides plugin are found on the plugin path
//
// ResolveSessionOpen maps a SessionOpen onto a session::SessionRequest and
// opens it with session::OpenSession (server/session/session_opener.h, the
// opener nerfvins-run uses too): the plugins of a map session follow its one
// rule, with the client's open.plugins as the explicit override where
// plugins.allow_client_choice allows it, the map catalog's entry (map.yaml's
// renderer, maps.overrides.<id>, plugins.default_descriptor) as the map's
// choice, and the preset's map.descriptor last. Status codes (the message
// names the field and the value):
//   INVALID_ARGUMENT  no calibration, bad calibration / noise / initial state /
//                     T_map_world, a bad preset name, bad estimator overrides,
//                     a map session without T_map_world or initial_state_in_map,
//                     a plugin name that is a path
//   NOT_FOUND         unknown calibration name, preset, map id or plugin
//   (plugin errors keep the plugin host's code, e.g. INTERNAL for dlopen)
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "nerfvins/v1/localization.pb.h"
#include "server/estimator/localizer.h"
#include "server/estimator/options.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/types.h"
#include "server/service/map_catalog.h"
#include "server/service/server_options.h"
#include "server/service/session_pipeline.h"

namespace nerfvins::service {

struct SensorCalibrationValue {
  CameraCalibration camera;
  ImuNoise imu;
};

/// Immutable after PrepareServerResources; shared by all sessions.
struct ServerResources {
  ServerOptions options;
  std::vector<std::string> tokens;  ///< empty = auth disabled
  std::map<std::string, SensorCalibrationValue> calibrations;
  /// The default preset (estimator options + its `map:` section), or the
  /// built-in defaults.
  estimator::LocalizerOptions default_options;
  std::unique_ptr<PluginHost> plugin_host;
  std::unique_ptr<MapCatalog> maps;
};

Result<std::shared_ptr<const ServerResources>> PrepareServerResources(const ServerOptions& options);

/// Loads <presets_dir>/<name>.yaml. INVALID_ARGUMENT for a bad name, NOT_FOUND
/// for a missing preset (listing the presets there).
Result<estimator::LocalizerOptions> LoadPreset(const ServerResources& res, const std::string& name);

/// Everything a session needs, resolved from its SessionOpen and opened.
struct SessionSetup {
  PipelineConfig pipeline;  ///< the opened Localizer
  std::string map_id;
  std::string renderer_plugin;
  std::string descriptor_plugin;
  std::string preset;  ///< the preset used ("" = built-in defaults)
  bool lossless = false;
  bool send_predicted_poses = false;
  std::string client_name;
};

Result<SessionSetup> ResolveSessionOpen(const ServerResources& res,
                                        const nerfvins::v1::SessionOpen& open);

}  // namespace nerfvins::service
