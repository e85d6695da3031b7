// The C ABI of the mesh renderer plugin (libnerfvins_renderer_mesh.so, "mesh").
// See README.md for the options and plugin_abi.h for the contract.
#include <yaml-cpp/yaml.h>

#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_mesh/mesh_options.h"
#include "plugins/renderer_mesh/rasterizer.h"
#include "plugins/renderer_mesh/scene.h"

namespace fs = std::filesystem;

namespace nerfvins::mesh {
namespace {

constexpr const char* kName = "mesh";
constexpr const char* kVersion = "1.0.0";
constexpr const char* kDescription =
    "CPU rasterizer of textured triangle meshes (SCENE_FORMAT.md): exact lens distortion, "
    "trilinear mipmapping, Lambertian shading, RGB + depth";
constexpr int64_t kMaxPixels = 64ll << 20;  // 64 Mpx per render

using sdk::ThrowIfError;

std::shared_ptr<const Scene> LoadSceneOrThrow(const std::string& dir, const std::string& context) {
  Result<std::shared_ptr<const Scene>> s = LoadScene(dir);
  if (!s.ok()) ThrowIfError(s.status().WithContext(context));
  return *s;
}

struct MeshRenderer : sdk::InstanceBase {
  MeshRendererOptions options;
  std::unique_ptr<ThreadPool> pool;
  std::shared_ptr<const Scene> scene;
  Rasterizer rasterizer;
  RenderBuffers buffers;
};

/// Applies a config document to an instance; all-or-nothing.
void ApplyConfig(MeshRenderer& self, const char* yaml) {
  sdk::CheckNotNull(yaml, "config_yaml");
  MeshRendererOptions o = self.options;
  bool scene_given = false;
  ThrowIfError(ApplyOptionsYaml(yaml, &o, &scene_given));
  std::shared_ptr<const Scene> scene = self.scene;
  if (scene_given) {
    scene = o.scene_dir.empty() ? nullptr
                                : LoadSceneOrThrow(o.scene_dir, "scene_dir '" + o.scene_dir + "'");
  }
  if (!self.pool || self.pool->num_threads() != o.ResolvedThreads())
    self.pool = std::make_unique<ThreadPool>(o.ResolvedThreads());
  self.options = o;
  self.scene = std::move(scene);
}

nv_status LoadMap(void* handle, const char* map_dir) {
  return sdk::Call<MeshRenderer>(handle, [&](MeshRenderer& self) {
    sdk::CheckNotNull(map_dir, "map_dir");
    const std::string dir = (fs::path(map_dir) / "scene").string();
    self.scene = LoadSceneOrThrow(dir, std::string("load_map('") + map_dir +
                                           "'): a mesh map holds its scene in <map_dir>/scene");
  });
}

nv_status Render(void* handle, const nv_pose* T_map_render, const nv_camera* camera,
                 nv_render_result* out) {
  return sdk::Call<MeshRenderer>(handle, [&](MeshRenderer& self) {
    sdk::CheckNotNull(out, "out");
    const SE3d T_world_cam = sdk::PoseArg(T_map_render, "T_map_render");
    const Camera model = sdk::CameraArg(camera, "camera");
    if (static_cast<int64_t>(model.width()) * model.height() > kMaxPixels)
      sdk::Fail(NV_ERR_RESOURCE_EXHAUSTED, "camera: " + std::to_string(model.width()) + "x" +
                                               std::to_string(model.height()) + " exceeds 64 Mpx");
    if (!self.scene)
      sdk::Fail(NV_ERR_FAILED_PRECONDITION,
                "no scene loaded: call load_map(map_dir) or set scene_dir in the config");
    RenderSettings settings;
    settings.near_m = self.options.near_m;
    settings.filter = self.options.texture_filter;
    settings.lod_bias = static_cast<float>(self.options.lod_bias);
    ThrowIfError(self.rasterizer.Render(*self.scene, T_world_cam, model, settings, *self.pool,
                                        &self.buffers));
    std::memset(out, 0, sizeof(*out));
    out->width = self.buffers.width;
    out->height = self.buffers.height;
    out->rgb = self.buffers.rgb.data();
    out->depth = self.buffers.depth.data();
    out->T_map_rendered = ToNvPose(T_world_cam);
    out->camera = *camera;
  });
}

nv_status BuildMap(const nv_build_request* request, const char** out_metrics_yaml) {
  return sdk::CallStatic([&] {
    sdk::CheckNotNull(request, "request");
    sdk::CheckNotNull(out_metrics_yaml, "out_metrics_yaml");
    *out_metrics_yaml = nullptr;
    sdk::CheckNotNull(request->map_dir, "request->map_dir");
    const std::string map_dir = request->map_dir;
    if (map_dir.empty()) sdk::Fail(NV_ERR_INVALID_ARGUMENT, "request->map_dir is empty");
    MeshRendererOptions o;
    bool scene_given = false;
    ThrowIfError(
        ApplyOptionsYaml(request->config_yaml ? request->config_yaml : "", &o, &scene_given)
            .WithContext("build_map"));
    std::string source;
    if (scene_given && !o.scene_dir.empty()) {
      source = o.scene_dir;
    } else {
      if (request->dataset_dir == nullptr || *request->dataset_dir == '\0')
        sdk::Fail(NV_ERR_INVALID_ARGUMENT,
                  "build_map: no dataset_dir and no scene_dir: the mesh renderer builds a map by "
                  "copying the dataset's scene/ folder");
      source = (fs::path(request->dataset_dir) / "scene").string();
    }
    std::error_code ec;
    if (!fs::is_directory(source, ec))
      sdk::Fail(NV_ERR_NOT_FOUND, "build_map: scene folder '" + source +
                                      "' not found (the mesh renderer copies the mapping "
                                      "dataset's scene/ folder into the map)");
    const sdk::Progress progress(request->progress, request->progress_user);
    progress.ReportOrThrow(0.0, "validating scene " + source);
    const std::shared_ptr<const Scene> scene = LoadSceneOrThrow(source, "build_map");

    const fs::path dest = fs::path(map_dir) / "scene";
    fs::create_directories(map_dir, ec);
    if (ec)
      sdk::Fail(NV_ERR_INTERNAL, "build_map: cannot create '" + map_dir + "': " + ec.message());
    std::vector<fs::path> files;
    uintmax_t total_bytes = 0;
    const bool same = fs::exists(dest, ec) && fs::equivalent(dest, source, ec);
    if (!same) {
      fs::remove_all(dest, ec);
      if (ec)
        sdk::Fail(NV_ERR_INTERNAL,
                  "build_map: cannot replace '" + dest.string() + "': " + ec.message());
      for (fs::recursive_directory_iterator it(source, ec), end; !ec && it != end; it.increment(ec))
        if (it->is_regular_file()) {
          files.push_back(fs::relative(it->path(), source));
          total_bytes += it->file_size();
        }
      if (ec)
        sdk::Fail(NV_ERR_INTERNAL, "build_map: cannot list '" + source + "': " + ec.message());
      uintmax_t done = 0;
      for (size_t i = 0; i < files.size(); ++i) {
        const fs::path to = dest / files[i];
        fs::create_directories(to.parent_path(), ec);
        if (!ec)
          fs::copy_file(fs::path(source) / files[i], to, fs::copy_options::overwrite_existing, ec);
        if (ec)
          sdk::Fail(NV_ERR_INTERNAL, "build_map: cannot copy '" +
                                         (fs::path(source) / files[i]).string() + "' to '" +
                                         to.string() + "': " + ec.message());
        done += fs::file_size(to, ec);
        progress.ReportOrThrow(total_bytes ? static_cast<double>(done) / total_bytes : 1.0,
                               "copied " + files[i].string());
      }
    }
    // The copy must load on its own (self-contained map).
    const std::shared_ptr<const Scene> copied = LoadSceneOrThrow(dest.string(), "build_map (copy)");
    progress.ReportOrThrow(1.0, "scene copied to " + dest.string());

    YAML::Emitter e;
    e << YAML::BeginMap;
    e << YAML::Key << "renderer" << YAML::Value << kName;
    e << YAML::Key << "model_file" << YAML::Value << "scene/scene.yaml";
    e << YAML::Key << "scene_name" << YAML::Value << copied->name;
    e << YAML::Key << "scene_meshes" << YAML::Value << copied->materials.size();
    e << YAML::Key << "scene_triangles" << YAML::Value << copied->triangles.size();
    e << YAML::Key << "scene_textures" << YAML::Value << copied->num_textures;
    e << YAML::Key << "scene_files_copied" << YAML::Value << files.size();
    e << YAML::Key << "scene_bytes_copied" << YAML::Value << static_cast<uint64_t>(total_bytes);
    e << YAML::EndMap;
    sdk::SetBuildMetrics(std::string(e.c_str()) + "\n", out_metrics_yaml);
  });
}

constexpr auto kCreate = sdk::CreateConfigured<MeshRenderer, ApplyConfig>;
constexpr auto kConfigure = sdk::Reconfigure<MeshRenderer, ApplyConfig>;
const nv_renderer_vtable_v1 kVtable = {kCreate, sdk::Destroy, kConfigure,    LoadMap,
                                       Render,  BuildMap,     sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::RendererPluginInfo(kName, kVersion, kDescription, &kVtable))

}  // namespace nerfvins::mesh
