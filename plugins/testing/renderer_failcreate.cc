// Test plugin: a renderer whose create() always fails with RESOURCE_EXHAUSTED
// and a specific message; the host must pass both through.
#include "plugins/testing/stub_renderer.h"

namespace {

constexpr const char* kMessage =
    "failcreate: simulated failure: cannot reserve 12 GiB of GPU memory";

nv_status FailCreate(const char* config_yaml, void** out) {
  return nerfvins::sdk::Create<nerfvins::testing_plugins::StubRenderer>(
      out, [&]() -> std::unique_ptr<nerfvins::testing_plugins::StubRenderer> {
        nerfvins::sdk::CheckNotNull(config_yaml, "config_yaml");
        nerfvins::sdk::Fail(NV_ERR_RESOURCE_EXHAUSTED, kMessage);
      });
}

const nv_renderer_vtable_v1 kVtable = [] {
  nv_renderer_vtable_v1 vt = nerfvins::testing_plugins::kStubVtable;
  vt.create = FailCreate;
  return vt;
}();

}  // namespace

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  return nerfvins::sdk::FillPluginInfo(out,
                                       nerfvins::testing_plugins::StubInfo("failcreate", &kVtable));
}
