// Test plugin: libnerfvins_renderer_wrongname.so reports the name "other".
// The host must refuse it with INVALID_ARGUMENT (name does not match file).
#include "plugins/testing/stub_renderer.h"

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  return nerfvins::sdk::FillPluginInfo(out, nerfvins::testing_plugins::StubInfo("other"));
}
