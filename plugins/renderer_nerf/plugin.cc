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
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/camera.h"
#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/build_map.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/model_file.h"
#include "plugins/renderer_nerf/nerf_options.h"
#include "plugins/renderer_nerf/thread_pool.h"

namespace {

namespace sdk = nerfvins::sdk;
namespace nf = nerfvins::nerf;
using nerfvins::Status;
using nerfvins::StatusCode;

constexpr const char* kVersion = "1.0.0";

nv_status ToNv(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return NV_OK;
    case StatusCode::kCancelled:
      return NV_ERR_CANCELLED;
    case StatusCode::kInvalidArgument:
      return NV_ERR_INVALID_ARGUMENT;
    case StatusCode::kNotFound:
      return NV_ERR_NOT_FOUND;
    case StatusCode::kResourceExhausted:
      return NV_ERR_RESOURCE_EXHAUSTED;
    case StatusCode::kFailedPrecondition:
      return NV_ERR_FAILED_PRECONDITION;
    case StatusCode::kOutOfRange:
      return NV_ERR_OUT_OF_RANGE;
    case StatusCode::kUnimplemented:
      return NV_ERR_UNIMPLEMENTED;
    case StatusCode::kDataLoss:
      return NV_ERR_DATA_LOSS;
    default:
      return NV_ERR_INTERNAL;
  }
}

void ThrowIfError(const Status& s) {
  if (!s.ok()) sdk::Fail(ToNv(s.code()), s.message());
}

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
  std::unique_ptr<nf::ThreadPool> pool;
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
      pool = std::make_unique<nf::ThreadPool>(options.threads);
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

void Destroy(void* handle) { sdk::Destroy(handle); }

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
    std::string model_file = nf::kModelFileName;
    const fs::path map_yaml = fs::path(map_dir) / "map.yaml";
    if (fs::exists(map_yaml, ec)) {
      YAML::Node n;
      try {
        n = YAML::LoadFile(map_yaml.string());
      } catch (const YAML::Exception& e) {
        sdk::Fail(NV_ERR_INVALID_ARGUMENT, map_yaml.string() + ": invalid YAML: " + e.what());
      }
      if (n.IsMap() && n["renderer"].IsMap() && n["renderer"]["name"].IsScalar() &&
          n["renderer"]["name"].Scalar() != "nerf")
        sdk::Fail(NV_ERR_FAILED_PRECONDITION, map_yaml.string() + ": the map is for renderer '" +
                                                  n["renderer"]["name"].Scalar() + "', not 'nerf'");
      if (n.IsMap() && n["model_file"].IsScalar()) model_file = n["model_file"].Scalar();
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
    const nv_pose pose = sdk::CheckPose(T_map_render, "T_map_render");
    const nv_camera& cam = sdk::CheckCamera(camera, "camera");
    if (!self.field)
      sdk::Fail(NV_ERR_FAILED_PRECONDITION, "render called before a successful load_map");
    auto c = nerfvins::Camera::Create(
        cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy,
        static_cast<nerfvins::DistortionModel>(cam.distortion_model),
        nerfvins::Vec4(cam.distortion[0], cam.distortion[1], cam.distortion[2], cam.distortion[3]));
    if (!c.ok()) sdk::Fail(NV_ERR_INVALID_ARGUMENT, "camera: " + c.status().message());
    const nerfvins::SE3d T(nerfvins::Quat(pose.qw, pose.qx, pose.qy, pose.qz),
                           nerfvins::Vec3(pose.tx, pose.ty, pose.tz));
    if (self.baked)
      ThrowIfError(
          self.renderer->RenderBaked(*self.baked, T, *c, self.options.render, &self.image));
    else
      ThrowIfError(self.renderer->Render(*self.field, T, *c, self.options.render, &self.image));
    const size_t n = self.image.rgb.size();
    self.rgb8.resize(n);
    for (size_t i = 0; i < n; ++i)
      self.rgb8[i] = static_cast<uint8_t>(std::lround(self.image.rgb[i] * 255.0f));
    out->width = self.image.width;
    out->height = self.image.height;
    out->rgb = self.rgb8.data();
    out->depth = self.image.depth.data();
    out->T_map_rendered = pose;
    out->camera = cam;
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
    // Owned by the plugin, valid until the next build_map on this thread.
    thread_local std::string metrics;
    metrics = report->ToYaml();
    if (out_metrics_yaml) *out_metrics_yaml = metrics.c_str();
  });
}

const char* LastError(void* handle) { return sdk::LastError(handle); }

const nv_renderer_vtable_v1 kVtable = {Create, Destroy,  Configure, LoadMap,
                                       Render, BuildMap, LastError};

}  // namespace

extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
  nv_plugin_v1 info{};
  info.struct_size = sizeof(nv_plugin_v1);
  info.abi_major = NV_ABI_MAJOR;
  info.abi_minor = NV_ABI_MINOR;
  info.kind = NV_KIND_RENDERER;
  info.name = "nerf";
  info.version = kVersion;
  info.description =
      "Multiresolution hash-grid radiance field (Mueller et al. 2022) trained and rendered on the "
      "CPU: "
      "RGB + z-depth; build_map trains model.nvnerf from transforms.json";
  info.renderer = &kVtable;
  info.descriptor = nullptr;
  return sdk::FillPluginInfo(out, info);
}
