// Test plugin: a file named libnerfvins_renderer_wrongkind.so whose entry
// point claims to be a descriptor plugin. The host must refuse it as a
// renderer with INVALID_ARGUMENT.
#include "plugins/testing/stub_renderer.h"

namespace {

struct Dummy : nerfvins::sdk::InstanceBase {};

nv_status Create(const char*, void** out) {
  return nerfvins::sdk::Create<Dummy>(out, [] { return std::make_unique<Dummy>(); });
}
void Destroy(void* h) { nerfvins::sdk::Destroy(h); }
nv_status Configure(void* h, const char*) {
  return nerfvins::sdk::Call<Dummy>(h, [](Dummy&) {});
}
nv_status Detect(void* h, const nv_image*, const nv_image*, int32_t, nv_features*) {
  return nerfvins::sdk::Call<Dummy>(
      h, [](Dummy&) { nerfvins::sdk::Fail(NV_ERR_UNIMPLEMENTED, "wrongkind: not implemented"); });
}
const char* LastError(void* h) { return nerfvins::sdk::LastError(h); }

const nv_descriptor_vtable_v1 kVtable = {Create, Destroy, Configure, Detect, LastError};

}  // namespace

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  nv_plugin_v1 info = nerfvins::testing_plugins::StubInfo("wrongkind");
  info.kind = NV_KIND_DESCRIPTOR;
  info.renderer = nullptr;
  info.descriptor = &kVtable;
  return nerfvins::sdk::FillPluginInfo(out, info);
}
