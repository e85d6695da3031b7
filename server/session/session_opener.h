// Opening a localization session: the ONE way `nerfvins-run` and the server
// (server/service/session_factory.h) turn a preset, a calibration, an
// optional initial state and an optional map into a running Localizer
// (server/estimator/localizer.h) with its estimator and, for map sessions,
// its map worker and plugins.
//
// Layering: above server/plugin_host (it creates the plugin instances) and
// below server/service and tools/ (which read their own inputs: preset files
// or preset names, Kalibr files or protobuf, map.yaml or the server's map
// catalog). The estimator library stays free of dlopen.
//
// THE PLUGIN RULE of a map session (ChooseMapPlugins), for every caller:
//
//   renderer          = explicit override   >  the map's renderer
//   descriptor        = explicit override   >  the map's descriptor  >  the preset's map.descriptor
//   descriptor config = the preset's map.descriptor_config if the chosen descriptor IS the
//                       preset's map.descriptor (same name), else none (the plugin's defaults):
//                       a configuration written for one descriptor never reaches another
//   renderer config   = the explicit one, for whichever renderer is chosen; else none
//
// Where each comes from:
//   explicit override  nerfvins-run --renderer / --renderer-config / --descriptor; the
//                      server: SessionOpen.plugins, only where plugins.allow_client_choice
//                      allows it (else the caller passes none)
//   the map's choice   renderer: map.yaml renderer.name, or the server's
//                      maps.overrides.<id>.renderer; descriptor: the server's
//                      maps.overrides.<id>.descriptor, else plugins.default_descriptor
//                      ("" = none). map.yaml names no descriptor, so a map folder given to
//                      nerfvins-run has none and the preset's is used.
//   the preset's       the `map:` section of the estimator preset (default descriptor orb)
// With short_plugin_names_only (the server), a chosen name that is a path is INVALID_ARGUMENT.
//
// Order of OpenSession (errors name what failed): the Localizer (options and
// calibration validated), the initial state, then the plugins (renderer,
// its load_map, descriptor) and the map update (Localizer::EnableMap; without
// T_map_world the map waits for Localizer::AlignMap).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/localizer.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/types.h"

namespace nerfvins::session {

/// A prior map as a session sees it.
struct MapSource {
  std::string dir;         ///< the map folder, handed to the renderer's load_map
  std::string name;        ///< names the map in errors (the map id, or the folder)
  std::string renderer;    ///< the map's renderer plugin (see the rule)
  std::string descriptor;  ///< the map's descriptor plugin ("" = none: the preset's)
};

/// Explicit plugin choices of the caller ("" = none).
struct PluginOverrides {
  std::string renderer;
  std::string renderer_config;  ///< YAML text for the chosen renderer
  std::string descriptor;
};

/// The plugins a map session uses, and their configuration (YAML text).
struct PluginChoice {
  std::string renderer;
  std::string renderer_config;
  std::string descriptor;
  std::string descriptor_config;
};

/// The rule of the file comment. INVALID_ARGUMENT when no renderer is named,
/// or (short_names_only) a chosen name contains '/'.
Result<PluginChoice> ChooseMapPlugins(const MapSource& map, const PluginOverrides& overrides,
                                      const estimator::MapPipelineOptions& preset,
                                      bool short_names_only = false);

/// A given initial state (Estimator::InitializeFromState).
struct SessionInitialState {
  int64_t t_imu_ns = 0;  ///< imu clock
  estimator::ImuState x;
  /// 15x15 covariance (state.h order); absent: the preset's initializer
  /// sigmas (InitialStateCovariance, server/sensor/initial_state.h).
  std::optional<estimator::Mat15> covariance;
  /// Names the state in errors ("open.initial_state", "--init gt").
  std::string origin = "initial state";
};

/// Everything a session is opened from.
struct SessionRequest {
  /// The preset (after the caller's own overrides of its keys).
  estimator::LocalizerOptions options;
  CameraCalibration calibration;
  ImuNoise imu_noise;
  /// Absent: static initialization from the IMU.
  std::optional<SessionInitialState> initial_state;
  /// Absent: a VIO-only session.
  std::optional<MapSource> map;
  PluginOverrides plugins;
  bool short_plugin_names_only = false;
  /// The map alignment (p_map = s R_map_world p_world + p_map_world). Absent
  /// for a map session: the map is loaded now and its update starts at
  /// Localizer::AlignMap.
  std::optional<Sim3d> T_map_world;
};

struct OpenedSession {
  std::unique_ptr<estimator::Localizer> localizer;
  /// Map sessions: the plugins chosen by the rule.
  std::optional<PluginChoice> plugins;
};

/// Opens a session (see the order in the file comment). Errors keep the
/// code of what failed: INVALID_ARGUMENT for bad options, calibration,
/// initial state or plugin names; the plugin host's and the plugin's own
/// codes for plugin errors (NOT_FOUND for an unknown plugin), with the
/// context "map '<name>': renderer|descriptor '<plugin>'".
Result<OpenedSession> OpenSession(const SessionRequest& request, const PluginHost& host);

}  // namespace nerfvins::session
