// The C ABI of the keyframe-baseline renderer (libnerfvins_renderer_keyframe.so,
// name "keyframe"). render() returns the stored keyframe that best matches the
// asked pose (keyframe_map.h), resized to the asked camera size, with the
// keyframe's pose as T_map_rendered and no depth. See README.md for the
// options and plugin_abi.h for the contract.
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "nerfvins/sdk/camera.h"
#include "plugins/renderer_keyframe/keyframe_map.h"
#include "plugins/renderer_keyframe/keyframe_options.h"

namespace nerfvins::keyframe {
namespace {

constexpr const char* kName = "keyframe";
constexpr const char* kVersion = "1.0.0";
constexpr const char* kDescription =
    "Keyframe baseline: returns the stored keyframe nearest to the asked pose (distance + "
    "optical-axis angle score), resized to the asked size, with the keyframe's own pose; no "
    "depth";
constexpr int64_t kMaxPixels = 64ll << 20;  // 64 Mpx per render

using sdk::ThrowIfError;

struct CachedImage {
  int keyframe = -1;
  uint64_t last_used = 0;
  cv::Mat rgb;
};

struct KeyframeRenderer : sdk::InstanceBase {
  KeyframeRendererOptions options;
  std::shared_ptr<const KeyframeMap> map;
  std::vector<CachedImage> cache;
  uint64_t tick = 0;
  cv::Mat out_rgb;  // the last render (plugin-owned buffer)
};

std::shared_ptr<const KeyframeMap> LoadMapOrThrow(const std::string& dir, bool preload,
                                                  std::vector<CachedImage>* cache) {
  Result<KeyframeMap> m = LoadKeyframeMap(dir);
  if (!m.ok()) ThrowIfError(m.status().WithContext("load_map('" + dir + "')"));
  auto map = std::make_shared<const KeyframeMap>(std::move(m).value());
  cache->clear();
  if (preload) {
    for (const Keyframe& k : map->keyframes) {
      Result<cv::Mat> img = LoadKeyframeImage(k);
      if (!img.ok()) ThrowIfError(img.status().WithContext("load_map('" + dir + "')"));
      cache->push_back({k.index, 0, *img});
    }
  }
  return map;
}

/// The decoded image of keyframe i (from the cache, else decoded and cached).
const cv::Mat& Image(KeyframeRenderer& self, int i) {
  ++self.tick;
  for (CachedImage& c : self.cache)
    if (c.keyframe == i) {
      c.last_used = self.tick;
      return c.rgb;
    }
  Result<cv::Mat> img = LoadKeyframeImage(self.map->keyframes[i]);
  if (!img.ok()) ThrowIfError(img.status());
  if (!self.options.preload && static_cast<int>(self.cache.size()) >= self.options.cache_size) {
    auto oldest =
        std::min_element(self.cache.begin(), self.cache.end(),
                         [](const auto& a, const auto& b) { return a.last_used < b.last_used; });
    self.cache.erase(oldest);
  }
  self.cache.push_back({i, self.tick, *img});
  return self.cache.back().rgb;
}

int Interpolation(const std::string& name, bool shrinking) {
  if (name == "nearest") return cv::INTER_NEAREST;
  if (name == "linear") return cv::INTER_LINEAR;
  if (name == "cubic") return cv::INTER_CUBIC;
  if (name == "area") return cv::INTER_AREA;
  return shrinking ? cv::INTER_AREA : cv::INTER_LINEAR;
}

void ApplyConfig(KeyframeRenderer& self, const char* yaml) {
  sdk::CheckNotNull(yaml, "config_yaml");
  KeyframeRendererOptions o = self.options;
  bool map_given = false;
  ThrowIfError(ApplyOptionsYaml(yaml, &o, &map_given));
  std::shared_ptr<const KeyframeMap> map = self.map;
  std::vector<CachedImage> cache = self.cache;
  if (map_given) {
    map = nullptr;
    cache.clear();
    if (!o.map_dir.empty()) map = LoadMapOrThrow(o.map_dir, o.preload, &cache);
  } else if (map && o.preload && !self.options.preload) {
    map = LoadMapOrThrow(map->map_dir, true, &cache);
  }
  self.options = o;
  self.map = std::move(map);
  self.cache = std::move(cache);
}

nv_status LoadMap(void* handle, const char* map_dir) {
  return sdk::Call<KeyframeRenderer>(handle, [&](KeyframeRenderer& self) {
    sdk::CheckNotNull(map_dir, "map_dir");
    std::vector<CachedImage> cache;
    auto map = LoadMapOrThrow(map_dir, self.options.preload, &cache);
    self.map = std::move(map);
    self.cache = std::move(cache);
  });
}

nv_status Render(void* handle, const nv_pose* T_map_render, const nv_camera* camera,
                 nv_render_result* out) {
  return sdk::Call<KeyframeRenderer>(handle, [&](KeyframeRenderer& self) {
    sdk::CheckNotNull(out, "out");
    const SE3d T = sdk::PoseArg(T_map_render, "T_map_render");
    const Camera asked = sdk::CameraArg(camera, "camera");
    const int width = asked.width(), height = asked.height();
    if (static_cast<int64_t>(width) * height > kMaxPixels)
      sdk::Fail(NV_ERR_RESOURCE_EXHAUSTED, "camera: " + std::to_string(width) + "x" +
                                               std::to_string(height) + " exceeds 64 Mpx");
    if (!self.map)
      sdk::Fail(NV_ERR_FAILED_PRECONDITION,
                "no map loaded: call load_map(map_dir) or set map_dir in the config");
    const Selection sel = SelectKeyframe(self.map->keyframes, T, self.options.selection);
    if (sel.keyframe < 0)
      sdk::Fail(
          NV_ERR_NOT_FOUND,
          "no keyframe within max_angle_deg " +
              std::to_string(self.options.selection.max_angle_deg) +
              (self.options.selection.max_distance_m > 0
                   ? " and max_distance_m " + std::to_string(self.options.selection.max_distance_m)
                   : std::string()) +
              " of the asked pose (" + std::to_string(self.map->keyframes.size()) + " keyframes)");
    const Keyframe& kf = self.map->keyframes[sel.keyframe];
    const cv::Mat& img = Image(self, sel.keyframe);
    Camera used = kf.camera;
    if (width == img.cols && height == img.rows) {
      img.copyTo(self.out_rgb);
    } else {
      const bool shrinking = width < img.cols || height < img.rows;
      cv::resize(img, self.out_rgb, cv::Size(width, height), 0, 0,
                 Interpolation(self.options.interpolation, shrinking));
      used = kf.camera.Resized(width, height);
    }
    if (!self.out_rgb.isContinuous()) self.out_rgb = self.out_rgb.clone();
    std::memset(out, 0, sizeof(*out));
    out->width = self.out_rgb.cols;
    out->height = self.out_rgb.rows;
    out->rgb = self.out_rgb.data;
    out->depth = nullptr;
    out->T_map_rendered = ToNvPose(kf.T_map_cam);
    out->camera = ToNvCamera(used);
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
    KeyframeRendererOptions o;
    ThrowIfError(ApplyOptionsYaml(request->config_yaml ? request->config_yaml : "", &o)
                     .WithContext("build_map"));
    const sdk::Progress progress(request->progress, request->progress_user);
    progress.ReportOrThrow(0.0, "reading " + map_dir + "/transforms.json");
    Result<KeyframeMap> m = LoadKeyframeMap(map_dir);
    if (!m.ok()) ThrowIfError(m.status().WithContext("build_map"));
    // Nothing to train: the keyframes are the map. Check that every image
    // decodes at its camera's size, so the map is known to be servable.
    uintmax_t bytes = 0;
    const size_t n = m->keyframes.size();
    for (size_t i = 0; i < n; ++i) {
      const Keyframe& k = m->keyframes[i];
      Result<cv::Mat> img = LoadKeyframeImage(k);
      if (!img.ok()) ThrowIfError(img.status().WithContext("build_map"));
      std::error_code ec;
      bytes += std::filesystem::file_size(k.image_path, ec);
      if (i % 10 == 0 || i + 1 == n)
        progress.ReportOrThrow(
            static_cast<double>(i + 1) / n,
            "checked keyframe " + std::to_string(i + 1) + "/" + std::to_string(n));
    }
    // Spacing: distance of each keyframe to its nearest neighbour.
    std::vector<double> nn(n, 0.0);
    for (size_t i = 0; i < n; ++i) {
      double best = std::numeric_limits<double>::infinity();
      for (size_t j = 0; j < n; ++j)
        if (j != i)
          best = std::min(best,
                          (m->keyframes[i].T_map_cam.p() - m->keyframes[j].T_map_cam.p()).norm());
      nn[i] = std::isfinite(best) ? best : 0.0;
    }
    std::vector<double> sorted = nn;
    std::sort(sorted.begin(), sorted.end());
    const Camera& c0 = m->keyframes.front().camera;
    YAML::Emitter e;
    e << YAML::BeginMap;
    e << YAML::Key << "renderer" << YAML::Value << kName;
    e << YAML::Key << "keyframes_checked" << YAML::Value << n;
    e << YAML::Key << "image_width" << YAML::Value << c0.width();
    e << YAML::Key << "image_height" << YAML::Value << c0.height();
    e << YAML::Key << "image_bytes" << YAML::Value << static_cast<uint64_t>(bytes);
    e << YAML::Key << "keyframe_spacing_median_m" << YAML::Value << sorted[n / 2];
    e << YAML::Key << "keyframe_spacing_max_m" << YAML::Value << sorted.back();
    e << YAML::EndMap;
    sdk::SetBuildMetrics(std::string(e.c_str()) + "\n", out_metrics_yaml);
    progress.ReportOrThrow(1.0, "checked " + std::to_string(n) + " keyframes (nothing to train)");
  });
}

constexpr auto kCreate = sdk::CreateConfigured<KeyframeRenderer, ApplyConfig>;
constexpr auto kConfigure = sdk::Reconfigure<KeyframeRenderer, ApplyConfig>;
const nv_renderer_vtable_v1 kVtable = {kCreate, sdk::Destroy, kConfigure,    LoadMap,
                                       Render,  BuildMap,     sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::RendererPluginInfo(kName, kVersion, kDescription, &kVtable))

}  // namespace nerfvins::keyframe
