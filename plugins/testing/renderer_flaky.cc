// Test plugin "flaky": a correct renderer (the stub's grey image) that fails
// or is slow on purpose, to test that map updates are skipped cleanly and
// the VIO goes on when a renderer misbehaves. Config (create / configure):
//   fail_every: N   every N-th render returns NV_ERR_INTERNAL (0 = never, 1 = always)
//   delay_ms: D     every render sleeps D ms first (0..60000)
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "plugins/testing/stub_renderer.h"

namespace {

using nerfvins::sdk::Fail;

struct Flaky : nerfvins::testing_plugins::StubRenderer {
  int fail_every = 0;
  int delay_ms = 0;
  std::atomic<long> renders{0};
};

void Parse(const char* yaml, Flaky* f) {
  nerfvins::sdk::CheckNotNull(yaml, "config_yaml");
  YAML::Node n;
  try {
    n = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    Fail(NV_ERR_INVALID_ARGUMENT, std::string("flaky: bad YAML: ") + e.what());
  }
  if (n.IsNull()) return;
  if (!n.IsMap()) Fail(NV_ERR_INVALID_ARGUMENT, "flaky: config must be a mapping");
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    int v = 0;
    try {
      v = kv.second.as<int>();
    } catch (const YAML::Exception&) {
      Fail(NV_ERR_INVALID_ARGUMENT, "flaky: " + k + " must be an integer");
    }
    if (k == "fail_every") {
      if (v < 0) Fail(NV_ERR_INVALID_ARGUMENT, "flaky: fail_every must be >= 0");
      f->fail_every = v;
    } else if (k == "delay_ms") {
      if (v < 0 || v > 60000)
        Fail(NV_ERR_INVALID_ARGUMENT, "flaky: delay_ms must be in [0, 60000]");
      f->delay_ms = v;
    } else {
      Fail(NV_ERR_INVALID_ARGUMENT, "flaky: unknown key '" + k + "' (fail_every, delay_ms)");
    }
  }
}

nv_status Create(const char* config_yaml, void** out) {
  return nerfvins::sdk::Create<Flaky>(out, [&] {
    auto f = std::make_unique<Flaky>();
    Parse(config_yaml, f.get());
    return f;
  });
}

nv_status Configure(void* h, const char* config_yaml) {
  return nerfvins::sdk::Call<Flaky>(h, [&](Flaky& f) { Parse(config_yaml, &f); });
}

nv_status Render(void* h, const nv_pose* pose, const nv_camera* camera, nv_render_result* out) {
  {
    const nv_status s = nerfvins::sdk::Call<Flaky>(h, [&](Flaky& f) {
      const long i = ++f.renders;
      if (f.delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(f.delay_ms));
      if (f.fail_every > 0 && i % f.fail_every == 0)
        Fail(NV_ERR_INTERNAL, "flaky: render " + std::to_string(i) + " failed on purpose");
    });
    if (s != NV_OK) return s;
  }
  return nerfvins::testing_plugins::StubRender(h, pose, camera, out);
}

const nv_renderer_vtable_v1 kVtable = [] {
  nv_renderer_vtable_v1 vt = nerfvins::testing_plugins::kStubVtable;
  vt.create = Create;
  vt.configure = Configure;
  vt.render = Render;
  return vt;
}();

}  // namespace

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  return nerfvins::sdk::FillPluginInfo(out, nerfvins::testing_plugins::StubInfo("flaky", &kVtable));
}
