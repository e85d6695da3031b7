// Test plugin: a renderer whose vtable lacks render(). The host must refuse
// it with UNIMPLEMENTED naming the function.
#include "plugins/testing/stub_renderer.h"

namespace {
const nv_renderer_vtable_v1 kVtable = [] {
  nv_renderer_vtable_v1 vt = nerfvins::testing_plugins::kStubVtable;
  vt.render = nullptr;
  return vt;
}();
}  // namespace

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  return nerfvins::sdk::FillPluginInfo(out,
                                       nerfvins::testing_plugins::StubInfo("missingfn", &kVtable));
}
