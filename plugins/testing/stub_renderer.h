// A minimal, correct renderer used by the test plugins in this folder: it
// renders a uniform grey image of the requested camera and no depth. Each
// test plugin reuses it and breaks exactly one thing (see the .cc files).
// Not installed; built only with the tests.
#pragma once

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"

namespace nerfvins::testing_plugins {

struct StubRenderer : sdk::InstanceBase {
  std::vector<uint8_t> rgb;
};

inline nv_status StubCreate(const char* config_yaml, void** out) {
  return sdk::Create<StubRenderer>(out, [&] {
    sdk::CheckNotNull(config_yaml, "config_yaml");
    return std::make_unique<StubRenderer>();
  });
}
inline nv_status StubConfigure(void* h, const char* config_yaml) {
  return sdk::Call<StubRenderer>(
      h, [&](StubRenderer&) { sdk::CheckNotNull(config_yaml, "config_yaml"); });
}
inline nv_status StubLoadMap(void* h, const char* map_dir) {
  return sdk::Call<StubRenderer>(h, [&](StubRenderer&) { sdk::CheckNotNull(map_dir, "map_dir"); });
}
inline nv_status StubRender(void* h, const nv_pose* pose, const nv_camera* camera,
                            nv_render_result* out) {
  return sdk::Call<StubRenderer>(h, [&](StubRenderer& self) {
    sdk::CheckNotNull(out, "out");
    const nv_pose p = sdk::CheckPose(pose, "T_map_render");
    const nv_camera& cam = sdk::CheckCamera(camera);
    self.rgb.assign(static_cast<size_t>(cam.width) * cam.height * 3, 128);
    std::memset(out, 0, sizeof(*out));
    out->width = cam.width;
    out->height = cam.height;
    out->rgb = self.rgb.data();
    out->depth = nullptr;
    out->T_map_rendered = p;
    out->camera = cam;
  });
}

inline const nv_renderer_vtable_v1 kStubVtable = {
    StubCreate, sdk::Destroy, StubConfigure, StubLoadMap, StubRender, nullptr, sdk::LastError};

/// The info struct of a stub renderer with the given name.
inline nv_plugin_v1 StubInfo(const char* name, const nv_renderer_vtable_v1* vtable = &kStubVtable) {
  return sdk::RendererPluginInfo(name, "0.0.1", "test plugin (plugins/testing), not for production",
                                 vtable);
}

}  // namespace nerfvins::testing_plugins
