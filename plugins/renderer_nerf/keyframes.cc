#include "plugins/renderer_nerf/keyframes.h"

#include <filesystem>
#include <limits>

#include "nerfvins/sdk/map_folder.h"
#include "nerfvins/sdk/map_images.h"

namespace nerfvins::nerf {

namespace fs = std::filesystem;

Result<KeyframeSet> LoadKeyframes(const std::string& map_dir, bool load_images) {
  const std::string file = (fs::path(map_dir) / map::kTransformsFile).string();
  NV_ASSIGN_OR_RETURN(const map::TransformsJson t, map::ReadTransformsJson(file));
  KeyframeSet set;
  set.map_dir = map_dir;
  if (t.bounds) {
    if (!((t.bounds->max - t.bounds->min).minCoeff() > 0.0))
      return InvalidArgumentError(
          file +
          ": nerfvins_scene_bounds: max must exceed min on every axis (the radiance "
          "field needs a box with volume)");
    set.has_scene_bounds = true;
    set.scene_bounds_min = t.bounds->min;
    set.scene_bounds_max = t.bounds->max;
  }
  if (load_images) NV_RETURN_IF_ERROR(map::CheckKeyframeImages(map_dir, t));
  set.frames.reserve(t.frames.size());
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const map::MapFrame& f = t.frames[i];
    Keyframe kf;
    kf.index = static_cast<int>(i);
    kf.file_path = f.file_path;
    kf.timestamp_ns = f.timestamp_ns;
    kf.T_map_cam = f.T_map_cam;
    kf.camera = t.CameraOf(i);
    if (load_images) {
      NV_ASSIGN_OR_RETURN(kf.rgb,
                          map::ReadKeyframeRgb(map::ResolveMapPath(map_dir, f.file_path), kf.camera,
                                               file + ": frames[" + std::to_string(i) + "]"));
    }
    set.frames.push_back(std::move(kf));
  }
  return set;
}

Status WriteTransformsJson(const std::string& path, const std::vector<Keyframe>& frames,
                           const Vec3* bmin, const Vec3* bmax) {
  if (frames.empty()) return InvalidArgumentError("WriteTransformsJson: no frames");
  map::TransformsJson t;
  t.camera = frames[0].camera;
  if (bmin != nullptr && bmax != nullptr) t.bounds = map::SceneBounds{*bmin, *bmax};
  for (size_t i = 0; i < frames.size(); ++i) {
    map::MapFrame f;
    f.index = static_cast<int>(i);
    f.file_path = frames[i].file_path;
    f.timestamp_ns = frames[i].timestamp_ns;
    f.T_map_cam = frames[i].T_map_cam;
    const Camera& c = frames[i].camera;
    if (c.model() != t.camera.model() || c.width() != t.camera.width() ||
        c.height() != t.camera.height() || c.params() != t.camera.params())
      f.camera = c;
    t.frames.push_back(std::move(f));
  }
  return map::WriteTransformsJson(path, t);
}

bool BearingTable::Matches(const Camera& c) const {
  return !xyz.empty() && c.width() == camera.width() && c.height() == camera.height() &&
         c.model() == camera.model() && c.params() == camera.params();
}

BearingTable ComputeBearings(const Camera& camera) {
  BearingTable t;
  t.camera = camera;
  const int w = camera.width(), h = camera.height();
  t.xyz.resize(static_cast<size_t>(w) * h * 3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      Vec3 b;
      float* o = t.xyz.data() + 3 * (static_cast<size_t>(v) * w + u);
      if (camera.Unproject(Vec2(u, v), &b) && b.allFinite()) {
        o[0] = static_cast<float>(b.x());
        o[1] = static_cast<float>(b.y());
        o[2] = static_cast<float>(b.z());
      } else {
        o[0] = o[1] = o[2] = std::numeric_limits<float>::quiet_NaN();
      }
    }
  return t;
}

}  // namespace nerfvins::nerf
