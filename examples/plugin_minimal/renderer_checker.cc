// renderer_checker: a minimal but complete NeRF-VINS renderer plugin
// (libnerfvins_renderer_checker.so), built out of tree against the installed
// SDK (docs/PLUGINS.md walks through it).
//
// The "map" is an infinite checkerboard floor: the plane z = plane_z of the
// map frame, squares of square_size metres, colour_a where
// floor(x / s) + floor(y / s) is even and colour_b where it is odd; rays that
// miss the plane (or hit it beyond max_depth) see the background and get no
// depth (NaN). For pixel (u, v) of a pinhole camera the ray in camera axes
// (OpenCV: x right, y down, z forward) is d_cam = ((u - cx) / fx, (v - cy) / fy, 1),
// in the map d_map = R_map_render d_cam from p_map_render, and it meets the
// plane at s = (plane_z - p_z) / d_z; since d_cam.z = 1, s is the z-depth.
//
// It renders the ideal pinhole image of the asked intrinsics and returns the
// camera it rendered with, i.e. the asked one with distortion_model NONE (the
// ABI's nv_render_result.camera: "the intrinsics the image was rendered with").
//
// Options (YAML mapping; every key optional; unknown keys are errors):
//   square_size: 0.25        # metres, > 0
//   plane_z: 0.0             # metres, finite
//   max_depth: 50.0          # metres, > 0
//   color_a: [230, 230, 230] # R, G, B in [0, 255]
//   color_b: [40, 40, 40]
//   background: [90, 140, 200]
// load_map(map_dir): the folder must exist; if it holds checker.yaml (the
// "model" that build_map writes; map.yaml's model_file when the folder has a
// map.yaml, read with the SDK's nerfvins/sdk/map_folder.h), its options are
// applied on top.
// build_map: writes the effective options of request->config_yaml to
// <map_dir>/checker.yaml and reports them as metrics, with model_file:
// checker.yaml so that nerfvins-map build records its checksum.
//
// Besides the header-only helpers it uses the SDK's C++ core (the static
// library NerfVins::plugin_sdk): map_folder.h and abi_conversions.h.
#include <yaml-cpp/yaml.h>

#include <sys/stat.h>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "nerfvins/sdk/map_folder.h"

namespace {

namespace sdk = nerfvins::sdk;

using Rgb = std::array<uint8_t, 3>;

struct Options {
  double square_size = 0.25;
  double plane_z = 0.0;
  double max_depth = 50.0;
  Rgb color_a{230, 230, 230};
  Rgb color_b{40, 40, 40};
  Rgb background{90, 140, 200};
};

[[noreturn]] void Invalid(const std::string& where, const std::string& message) {
  sdk::Fail(NV_ERR_INVALID_ARGUMENT, "checker " + where + ": " + message);
}

double ReadNumber(const YAML::Node& value, const std::string& where, const std::string& key) {
  double v = 0;
  if (!value.IsScalar() || !YAML::convert<double>::decode(value, v) || !std::isfinite(v))
    Invalid(where, key + " must be a finite number");
  return v;
}

Rgb ReadColor(const YAML::Node& value, const std::string& where, const std::string& key) {
  if (!value.IsSequence() || value.size() != 3)
    Invalid(where, key + " must be a list of 3 integers [R, G, B]");
  Rgb c{};
  for (size_t i = 0; i < 3; ++i) {
    int v = 0;
    if (!value[i].IsScalar() || !YAML::convert<int>::decode(value[i], v) || v < 0 || v > 255)
      Invalid(where, key + "[" + std::to_string(i) + "] must be an integer in [0, 255]");
    c[i] = static_cast<uint8_t>(v);
  }
  return c;
}

/// Applies the keys of a YAML document to *options (all or nothing). `where`
/// names the source in errors ("config", "/maps/m/checker.yaml").
void ApplyYaml(const char* yaml, const std::string& where, Options* options) {
  sdk::CheckNotNull(yaml, "config_yaml");
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    Invalid(where, std::string("invalid YAML: ") + e.what());
  }
  if (!root || root.IsNull()) return;  // "" keeps the defaults
  if (!root.IsMap()) Invalid(where, "must be a YAML mapping");
  Options o = *options;
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key == "square_size") {
      o.square_size = ReadNumber(kv.second, where, key);
      if (!(o.square_size > 0)) Invalid(where, "square_size must be > 0");
    } else if (key == "plane_z") {
      o.plane_z = ReadNumber(kv.second, where, key);
    } else if (key == "max_depth") {
      o.max_depth = ReadNumber(kv.second, where, key);
      if (!(o.max_depth > 0)) Invalid(where, "max_depth must be > 0");
    } else if (key == "color_a") {
      o.color_a = ReadColor(kv.second, where, key);
    } else if (key == "color_b") {
      o.color_b = ReadColor(kv.second, where, key);
    } else if (key == "background") {
      o.background = ReadColor(kv.second, where, key);
    } else {
      Invalid(where,
              "unknown key '" + key +
                  "' (expected square_size, plane_z, max_depth, color_a, color_b, background)");
    }
  }
  *options = o;
}

std::string ToYaml(const Options& o) {
  auto color = [](const Rgb& c) {
    return "[" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " + std::to_string(c[2]) +
           "]";
  };
  std::ostringstream s;
  s.precision(17);
  s << "square_size: " << o.square_size << "\nplane_z: " << o.plane_z
    << "\nmax_depth: " << o.max_depth << "\ncolor_a: " << color(o.color_a)
    << "\ncolor_b: " << color(o.color_b) << "\nbackground: " << color(o.background) << "\n";
  return s.str();
}

bool IsDirectory(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

/// One instance: its options and the output buffers it owns (valid until the
/// next call on the instance, as the ABI requires).
struct Checker : sdk::InstanceBase {
  Options options;
  std::vector<uint8_t> rgb;
  std::vector<float> depth;
};

/// create and configure (sdk::CreateConfigured / sdk::Reconfigure in the
/// vtable): errors go to last_error, a failed create leaves *out_handle NULL
/// and a failed configure changes nothing.
void ApplyConfig(Checker& self, const char* config_yaml) {
  ApplyYaml(config_yaml, "config", &self.options);
}

nv_status LoadMap(void* handle, const char* map_dir) {
  return sdk::Call<Checker>(handle, [&](Checker& self) {
    sdk::CheckNotNull(map_dir, "map_dir");
    const std::string dir(map_dir);
    if (!IsDirectory(dir))
      sdk::Fail(NV_ERR_NOT_FOUND, "checker: map folder '" + dir + "' not found");
    // map.yaml (written by nerfvins-map build), when the folder has one, through
    // the SDK's map folder library: a bad map.yaml is refused with the same
    // message as by the server and the tools, and it names the model file (the
    // host has checked its model_sha256 before calling load_map).
    std::string model = dir + "/checker.yaml";
    const std::string map_yaml = dir + "/" + nerfvins::map::kMapYamlFile;
    if (std::ifstream(map_yaml).good()) {
      const nerfvins::map::MapYaml m = sdk::ValueOrThrow(nerfvins::map::ReadMapYaml(map_yaml));
      if (!m.model_file.empty()) model = nerfvins::map::ResolveMapPath(dir, m.model_file);
    }
    std::ifstream in(model);
    if (!in) return;  // no model file: keep the configured options
    std::stringstream text;
    text << in.rdbuf();
    ApplyYaml(text.str().c_str(), model, &self.options);
  });
}

nv_status Render(void* handle, const nv_pose* T_map_render, const nv_camera* camera,
                 nv_render_result* out) {
  return sdk::Call<Checker>(handle, [&](Checker& self) {
    sdk::CheckNotNull(out, "out");
    const nv_pose pose = sdk::CheckPose(T_map_render, "T_map_render");  // normalized quaternion
    const nv_camera& cam = sdk::CheckCamera(camera, "camera");
    const sdk::PoseMatrix T = sdk::ToMatrix(pose);
    const Options& o = self.options;
    const size_t n = static_cast<size_t>(cam.width) * cam.height;
    self.rgb.resize(3 * n);
    self.depth.resize(n);
    const float kNoDepth = std::numeric_limits<float>::quiet_NaN();
    for (int v = 0; v < cam.height; ++v) {
      const double y = (v - cam.cy) / cam.fy;
      for (int u = 0; u < cam.width; ++u) {
        const double x = (u - cam.cx) / cam.fx;
        // d_map = R_map_render * (x, y, 1).
        const double dx = T.R[0] * x + T.R[1] * y + T.R[2];
        const double dy = T.R[3] * x + T.R[4] * y + T.R[5];
        const double dz = T.R[6] * x + T.R[7] * y + T.R[8];
        const size_t i = static_cast<size_t>(v) * cam.width + u;
        const Rgb* color = &o.background;
        float depth = kNoDepth;
        const double s = std::abs(dz) > 1e-12 ? (o.plane_z - T.t[2]) / dz : -1.0;
        if (s > 0 && s <= o.max_depth) {
          const double qx = std::floor((T.t[0] + s * dx) / o.square_size);
          const double qy = std::floor((T.t[1] + s * dy) / o.square_size);
          // fmod keeps the parity right for any magnitude (no integer overflow).
          const bool odd = std::fmod(std::abs(qx + qy), 2.0) == 1.0;
          color = odd ? &o.color_b : &o.color_a;
          depth = static_cast<float>(s);
        }
        std::memcpy(&self.rgb[3 * i], color->data(), 3);
        self.depth[i] = depth;
      }
    }
    std::memset(out, 0, sizeof(*out));
    out->width = cam.width;
    out->height = cam.height;
    out->rgb = self.rgb.data();
    out->depth = self.depth.data();
    out->T_map_rendered = pose;
    out->camera = cam;
    out->camera.distortion_model = NV_DISTORTION_NONE;  // rendered as an ideal pinhole
    for (double& k : out->camera.distortion) k = 0.0;
  });
}

nv_status BuildMap(const nv_build_request* request, const char** out_metrics_yaml) {
  // Handle-less call: errors go to the thread-local store (last_error(NULL)).
  return sdk::CallStatic([&] {
    sdk::CheckNotNull(request, "request");
    sdk::CheckNotNull(out_metrics_yaml, "out_metrics_yaml");
    *out_metrics_yaml = nullptr;
    sdk::CheckNotNull(request->map_dir, "request.map_dir");
    const std::string dir(request->map_dir);
    if (!IsDirectory(dir))
      sdk::Fail(NV_ERR_NOT_FOUND, "checker: map folder '" + dir + "' not found");
    const sdk::Progress progress(request->progress, request->progress_user);
    progress.ReportOrThrow(0.0, "checker: reading options");
    Options o;
    ApplyYaml(request->config_yaml != nullptr ? request->config_yaml : "", "build config", &o);
    const std::string model = dir + "/checker.yaml";
    const std::string text = ToYaml(o);
    std::ofstream file(model, std::ios::trunc);
    file << text;
    file.close();
    if (!file) sdk::Fail(NV_ERR_INTERNAL, "checker: cannot write '" + model + "'");
    progress.ReportOrThrow(1.0, "checker: wrote " + model);
    // Kept by the plugin until the next build_map on this thread.
    // model_file: the host checksums it into map.yaml (model_sha256).
    sdk::SetBuildMetrics(
        "model_file: checker.yaml\nchecker_square_size: " + std::to_string(o.square_size) + "\n",
        out_metrics_yaml);
  });
}

// Static storage: the host keeps a pointer to this vtable. destroy and
// last_error are the SDK's (sdk::Destroy, sdk::LastError).
constexpr auto kCreate = sdk::CreateConfigured<Checker, ApplyConfig>;
constexpr auto kConfigure = sdk::Reconfigure<Checker, ApplyConfig>;
const nv_renderer_vtable_v1 kVtable = {kCreate, sdk::Destroy, kConfigure,    LoadMap,
                                       Render,  BuildMap,     sdk::LastError};

}  // namespace

// The only exported symbol. The name must match the file name
// libnerfvins_renderer_checker.so.
NV_PLUGIN_DEFINE_ENTRY_V1(sdk::RendererPluginInfo(
    "checker", "1.0.0", "example: an infinite checkerboard floor (examples/plugin_minimal)",
    &kVtable))
