// Test plugin: a renderer whose entry point reports ABI 99.0. The host must
// refuse it with FAILED_PRECONDITION naming both versions.
#include "plugins/testing/stub_renderer.h"

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  nv_plugin_v1 info = nerfvins::testing_plugins::StubInfo("abi99");
  info.abi_major = 99;
  info.abi_minor = 0;
  return nerfvins::sdk::FillPluginInfo(out, info);
}
