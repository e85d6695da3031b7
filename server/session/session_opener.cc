#include "server/session/session_opener.h"

#include <utility>

namespace nerfvins::session {

Result<PluginChoice> ChooseMapPlugins(const MapSource& map, const PluginOverrides& overrides,
                                      const estimator::MapPipelineOptions& preset,
                                      bool short_names_only) {
  PluginChoice c;
  c.renderer = !overrides.renderer.empty() ? overrides.renderer : map.renderer;
  c.renderer_config = overrides.renderer_config;
  if (!overrides.descriptor.empty()) {
    c.descriptor = overrides.descriptor;
  } else if (!map.descriptor.empty()) {
    c.descriptor = map.descriptor;
  } else {
    c.descriptor = preset.descriptor;
  }
  if (c.descriptor == preset.descriptor) c.descriptor_config = preset.descriptor_config;
  if (c.renderer.empty())
    return InvalidArgumentError("map '" + map.name + "' names no renderer plugin");
  if (c.descriptor.empty())
    return InvalidArgumentError("map '" + map.name + "': no descriptor plugin is named");
  if (short_names_only) {
    for (const std::string* n : {&c.renderer, &c.descriptor}) {
      if (n->find('/') != std::string::npos)
        return InvalidArgumentError("plugin names are short names, not paths: '" + *n + "'");
    }
  }
  return c;
}

Result<OpenedSession> OpenSession(const SessionRequest& req, const PluginHost& host) {
  OpenedSession out;
  NV_ASSIGN_OR_RETURN(out.localizer,
                      estimator::Localizer::Create(req.options, req.calibration, req.imu_noise));
  if (req.initial_state) {
    const SessionInitialState& init = *req.initial_state;
    const estimator::Mat15* P = init.covariance ? &*init.covariance : nullptr;
    NV_RETURN_IF_ERROR(
        out.localizer->InitializeFromState(init.t_imu_ns, init.x, P).WithContext(init.origin));
  }
  if (!req.map) return out;

  const MapSource& map = *req.map;
  NV_ASSIGN_OR_RETURN(PluginChoice choice, ChooseMapPlugins(map, req.plugins, req.options.map,
                                                            req.short_plugin_names_only));
  const std::string where = "map '" + map.name + "'";
  const std::string r_where = where + ": renderer '" + choice.renderer + "'";
  Result<std::unique_ptr<PluginRenderer>> r =
      host.CreateRenderer(choice.renderer, choice.renderer_config);
  if (!r.ok()) return r.status().WithContext(r_where);
  NV_RETURN_IF_ERROR((*r)->LoadMap(map.dir).WithContext(r_where + " load_map"));
  Result<std::unique_ptr<PluginDescriptorExtractor>> d =
      host.CreateDescriptor(choice.descriptor, choice.descriptor_config);
  if (!d.ok()) return d.status().WithContext(where + ": descriptor '" + choice.descriptor + "'");
  NV_RETURN_IF_ERROR(
      out.localizer->EnableMap(std::move(*r), std::move(*d), req.T_map_world).WithContext(where));
  out.plugins = std::move(choice);
  return out;
}

}  // namespace nerfvins::session
