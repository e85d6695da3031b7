// Test plugin: a minimal but correct renderer (uniform grey image, no depth)
// with a build_map that reports progress, honours cancellation and writes a
// marker file. Used to test the host's adapters and BuildMap.
#include <fstream>

#include "plugins/testing/stub_renderer.h"

namespace {

const char* g_metrics = "stub_metric: 7\n";

nv_status BuildMap(const nv_build_request* request, const char** out_metrics_yaml) {
  return nerfvins::sdk::CallStatic([&] {
    nerfvins::sdk::CheckNotNull(request, "request");
    nerfvins::sdk::CheckNotNull(out_metrics_yaml, "out_metrics_yaml");
    nerfvins::sdk::CheckNotNull(request->map_dir, "request->map_dir");
    *out_metrics_yaml = nullptr;
    const nerfvins::sdk::Progress progress(request->progress, request->progress_user);
    for (int i = 0; i <= 4; ++i)
      progress.ReportOrThrow(i / 4.0, "stub step " + std::to_string(i) + "/4");
    const std::string marker = std::string(request->map_dir) + "/stub_model.txt";
    std::ofstream f(marker);
    if (!f) nerfvins::sdk::Fail(NV_ERR_NOT_FOUND, "cannot write " + marker);
    f << "stub model\n";
    *out_metrics_yaml = g_metrics;
  });
}

const nv_renderer_vtable_v1 kVtable = [] {
  nv_renderer_vtable_v1 vt = nerfvins::testing_plugins::kStubVtable;
  vt.build_map = BuildMap;
  return vt;
}();

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(nerfvins::testing_plugins::StubInfo("stub", &kVtable))
