// The "nerf" renderer plugin: C ABI v1 (plugins/sdk/include/nerfvins/plugin_abi.h)
// over the hash-grid radiance field of this folder.
//
//   create(yaml)      options (nerf_options.h; render.*, threads; the rest is
//                     accepted for build_map and validated)
//   load_map(dir)     <dir>/map.yaml's model_file (default model.nvnerf); with
//                     render.mode = baked (the default) the field is baked here
//   render(...)       RGB8 + float z-depth (0 = unknown) at the asked pose
//   build_map(req)    trains <map_dir>/model.nvnerf from transforms.json; the
//                     metrics YAML (psnr_heldout, ssim_heldout, ...) is returned
#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/map_folder.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/build_map.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/model_file.h"
#include "plugins/renderer_nerf/nerf_options.h"

namespace {

namespace sdk = nerfvins::sdk;
namespace nf = nerfvins::nerf;
using nerfvins::Status;

constexpr const char* kVersion = "1.0.0";
constexpr const char* kDescription =
    "Multiresolution hash-grid radiance field (Mueller et al. 2022) trained and rendered on the "
    "CPU: RGB + z-depth; build_map trains model.nvnerf from transforms.json";

using sdk::ThrowIfError;

nf::NerfOptions ParseOrThrow(const char* yaml, const nf::NerfOptions& base, const char* origin) {
  sdk::CheckNotNull(yaml, "config_yaml");
  auto o = nf::ParseNerfOptions(yaml, base, origin);
  ThrowIfError(o.status());
  return *o;
}

nf::NerfOptions Defaults() {
  auto o = nf::PresetOptions("default");
  return *o;
}

struct NerfRenderer : sdk::InstanceBase {
  nf::NerfOptions options;
  std::unique_ptr<nerfvins::ThreadPool> pool;
  std::unique_ptr<nf::FieldRenderer> renderer;
  std::optional<nf::NerfField> field;
  nf::RenderedImage image;
  std::vector<uint8_t> rgb8;

  // The occupancy grid as trained, and re-thresholded for render.occupancy_threshold.
  void ApplyOccupancy() {
    if (!field) return;
    if (options.render.occupancy_threshold > 0)
      field->ApplyOccupancyThreshold(options.render.occupancy_threshold);
    else
      field->occupancy.SetBits(trained_bits);
  }
  std::vector<uint64_t> trained_bits;

  // render.mode = baked: the baked copy of the field, remade when an option it
  // depends on changes.
  std::optional<nf::BakedField> baked;
  std::string baked_key;
  void UpdateBake() {
    if (!field || options.render.mode != "baked") {
      baked.reset();
      baked_key.clear();
      return;
    }
    const nf::RenderOptions& r = options.render;
    const std::string key = std::to_string(r.bake_subdivision) + "/" +
                            std::to_string(r.bake_min_alpha) + "/" + std::to_string(r.step_scale) +
                            "/" + std::to_string(r.occupancy_threshold) + "/" +
                            std::to_string(r.bake_max_mb);
    if (baked && key == baked_key) return;
    baked.reset();
    auto b = nf::BakedField::Bake(*field, r.bake_subdivision, r.bake_min_alpha, r.step_scale,
                                  pool.get(), r.bake_max_mb);
    ThrowIfError(b.status());
    baked = std::move(*b);
    baked_key = key;
  }

  void Apply(const nf::NerfOptions& o) {
    const bool new_pool = !pool || o.threads != options.threads;
    options = o;
    ApplyOccupancy();
    if (new_pool) {
      renderer.reset();
      pool = std::make_unique<nerfvins::ThreadPool>(options.threads);
      renderer = std::make_unique<nf::FieldRenderer>(pool.get());
    }
    baked_key.clear();  // the occupancy bits may have changed: re-bake
    UpdateBake();
  }
};

nv_status Create(const char* config_yaml, void** out_handle) {
  return sdk::Create<NerfRenderer>(out_handle, [&]() {
    auto r = std::make_unique<NerfRenderer>();
    r->Apply(ParseOrThrow(config_yaml, Defaults(), "nerf config"));
    return r;
  });
}

nv_status Configure(void* handle, const char* config_yaml) {
  return sdk::Call<NerfRenderer>(handle, [&](NerfRenderer& self) {
    self.Apply(ParseOrThrow(config_yaml, self.options, "nerf config"));
  });
}

nv_status LoadMap(void* handle, const char* map_dir) {
  return sdk::Call<NerfRenderer>(handle, [&](NerfRenderer& self) {
    sdk::CheckNotNull(map_dir, "map_dir");
    namespace fs = std::filesystem;
    std::error_code ec;
    if (!fs::is_directory(map_dir, ec))
      sdk::Fail(NV_ERR_NOT_FOUND, std::string("map folder '") + map_dir + "' does not exist");
    // map.yaml (when the folder has one, read by the SDK: unknown keys and other
    // versions are refused with the reader's message) names the model file; the
    // host has verified its checksum (map::OpenMapFolder) before load_map.
    std::string model_file = nf::kModelFileName;
    const fs::path map_yaml = fs::path(map_dir) / nerfvins::map::kMapYamlFile;
    if (fs::exists(map_yaml, ec)) {
      const nerfvins::map::MapYaml yaml =
          sdk::ValueOrThrow(nerfvins::map::ReadMapYaml(map_yaml.string()));
      if (yaml.renderer_name != "nerf")
        sdk::Fail(NV_ERR_FAILED_PRECONDITION, map_yaml.string() + ": the map is for renderer '" +
                                                  yaml.renderer_name + "', not 'nerf'");
      if (!yaml.model_file.empty()) model_file = yaml.model_file;
    }
    const fs::path path = fs::path(map_dir) / model_file;
    auto field = nf::LoadField(path.string());
    ThrowIfError(field.status());
    self.field = std::move(*field);
    self.trained_bits = self.field->occupancy.bits();
    self.ApplyOccupancy();
    self.baked.reset();
    self.baked_key.clear();
    self.UpdateBake();
  });
}

nv_status Render(void* handle, const nv_pose* T_map_render, const nv_camera* camera,
                 nv_render_result* out) {
  return sdk::Call<NerfRenderer>(handle, [&](NerfRenderer& self) {
    sdk::CheckNotNull(out, "out");
    const nerfvins::SE3d T = sdk::PoseArg(T_map_render, "T_map_render");
    const nerfvins::Camera c = sdk::CameraArg(camera, "camera");
    if (!self.field)
      sdk::Fail(NV_ERR_FAILED_PRECONDITION, "render called before a successful load_map");
    if (self.baked)
      ThrowIfError(self.renderer->RenderBaked(*self.baked, T, c, self.options.render, &self.image));
    else
      ThrowIfError(self.renderer->Render(*self.field, T, c, self.options.render, &self.image));
    const size_t n = self.image.rgb.size();
    self.rgb8.resize(n);
    for (size_t i = 0; i < n; ++i)
      self.rgb8[i] = static_cast<uint8_t>(std::lround(self.image.rgb[i] * 255.0f));
    out->width = self.image.width;
    out->height = self.image.height;
    out->rgb = self.rgb8.data();
    out->depth = self.image.depth.data();
    out->T_map_rendered = nerfvins::ToNvPose(T);
    out->camera = *camera;
  });
}

nv_status BuildMap(const nv_build_request* request, const char** out_metrics_yaml) {
  return sdk::CallStatic([&]() {
    sdk::CheckNotNull(request, "request");
    sdk::CheckNotNull(request->map_dir, "request->map_dir");
    if (out_metrics_yaml) *out_metrics_yaml = nullptr;
    const nf::NerfOptions options = ParseOrThrow(request->config_yaml ? request->config_yaml : "",
                                                 Defaults(), "nerf build config");
    sdk::Progress progress(request->progress, request->progress_user);
    auto report =
        nf::BuildNerfMap(request->map_dir, options,
                         [&](double f, const std::string& msg) { return progress.Report(f, msg); });
    ThrowIfError(report.status());
    sdk::SetBuildMetrics(report->ToYaml(), out_metrics_yaml);
  });
}

const nv_renderer_vtable_v1 kVtable = {Create, sdk::Destroy, Configure,     LoadMap,
                                       Render, BuildMap,     sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::RendererPluginInfo("nerf", kVersion, kDescription, &kVtable))
