#include "plugins/renderer_mesh/mesh_options.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <thread>

namespace nerfvins::mesh {

Status MeshRendererOptions::Validate() const {
  if (threads < 0 || threads > 256)
    return InvalidArgumentError("threads must be in [0, 256] (0 = hardware concurrency), got " +
                                std::to_string(threads));
  if (!(near_m > 0.0 && near_m <= 100.0) || !std::isfinite(near_m))
    return InvalidArgumentError("near_m must be in (0, 100] metres, got " + std::to_string(near_m));
  if (!(lod_bias >= -4.0 && lod_bias <= 4.0))
    return InvalidArgumentError("lod_bias must be in [-4, 4], got " + std::to_string(lod_bias));
  return Status::Ok();
}

int MeshRendererOptions::ResolvedThreads() const {
  if (threads > 0) return threads;
  const unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(std::min(hc, 256u));
}

Status ApplyOptionsYaml(const std::string& yaml, MeshRendererOptions* options,
                        bool* scene_dir_given) {
  if (scene_dir_given) *scene_dir_given = false;
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(std::string("mesh renderer config: invalid YAML: ") + e.what());
  }
  if (!root || root.IsNull()) return Status::Ok();
  if (!root.IsMap())
    return InvalidArgumentError("mesh renderer config must be a YAML mapping (key: value)");
  MeshRendererOptions o = *options;
  bool has_scene = false;
  try {
    for (const auto& kv : root) {
      const std::string key = kv.first.Scalar();
      const YAML::Node& v = kv.second;
      auto bad = [&](const std::string& what) {
        return InvalidArgumentError("mesh renderer config: " + key + ": " + what + ", got '" +
                                    (v.IsScalar() ? v.Scalar() : std::string("(not a scalar)")) +
                                    "'");
      };
      if (key == "threads") {
        if (!v.IsScalar() || !YAML::convert<int>::decode(v, o.threads))
          return bad("must be an integer");
      } else if (key == "scene_dir") {
        if (!v.IsScalar()) return bad("must be a folder path");
        o.scene_dir = v.Scalar();
        has_scene = true;
      } else if (key == "near_m") {
        if (!v.IsScalar() || !YAML::convert<double>::decode(v, o.near_m))
          return bad("must be a number");
      } else if (key == "texture_filter") {
        if (!v.IsScalar()) return bad("must be trilinear, bilinear or nearest");
        Result<TextureFilter> f = ParseTextureFilter(v.Scalar());
        if (!f.ok()) return bad("must be trilinear, bilinear or nearest");
        o.texture_filter = *f;
      } else if (key == "lod_bias") {
        if (!v.IsScalar() || !YAML::convert<double>::decode(v, o.lod_bias))
          return bad("must be a number");
      } else {
        return InvalidArgumentError(
            "mesh renderer config: unknown key '" + key +
            "' (allowed: threads, scene_dir, near_m, texture_filter, lod_bias)");
      }
    }
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(std::string("mesh renderer config: ") + e.what());
  }
  Status s = o.Validate();
  if (!s.ok()) return s.WithContext("mesh renderer config");
  *options = o;
  if (scene_dir_given) *scene_dir_given = has_scene;
  return Status::Ok();
}

}  // namespace nerfvins::mesh
