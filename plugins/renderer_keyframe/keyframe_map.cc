#include "plugins/renderer_keyframe/keyframe_map.h"

#include <cmath>
#include <filesystem>

#include "nerfvins/sdk/map_folder.h"
#include "nerfvins/sdk/map_images.h"

namespace nerfvins::keyframe {

namespace fs = std::filesystem;

Result<KeyframeMap> LoadKeyframeMap(const std::string& map_dir) {
  std::error_code ec;
  if (!fs::is_directory(map_dir, ec))
    return NotFoundError("keyframe map: folder '" + map_dir + "' not found");
  const std::string file = (fs::path(map_dir) / map::kTransformsFile).string();
  NV_ASSIGN_OR_RETURN(const map::TransformsJson t, map::ReadTransformsJson(file));
  NV_RETURN_IF_ERROR(map::CheckKeyframeImages(map_dir, t));
  KeyframeMap m;
  m.map_dir = map_dir;
  m.keyframes.reserve(t.frames.size());
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const map::MapFrame& f = t.frames[i];
    Keyframe k;
    k.index = static_cast<int>(i);
    k.what = file + ": frames[" + std::to_string(i) + "]";
    k.file_path = f.file_path;
    k.image_path = map::ResolveMapPath(map_dir, f.file_path);
    k.timestamp_ns = f.timestamp_ns;
    k.T_map_cam = f.T_map_cam;
    k.camera = t.CameraOf(i);
    m.keyframes.push_back(std::move(k));
  }
  return m;
}

Selection SelectKeyframe(const std::vector<Keyframe>& keyframes, const SE3d& T_map_render,
                         const SelectionWeights& w) {
  Selection best;
  const Vec3 p = T_map_render.p();
  const Vec3 z = T_map_render.R().col(2);
  const double max_angle = w.max_angle_deg * 3.14159265358979323846 / 180.0;
  for (size_t i = 0; i < keyframes.size(); ++i) {
    const double d = (keyframes[i].T_map_cam.p() - p).norm();
    const Vec3 zk = keyframes[i].T_map_cam.R().col(2);
    const double a = std::atan2(zk.cross(z).norm(), zk.dot(z));
    if (a > max_angle) continue;
    if (w.max_distance_m > 0.0 && d > w.max_distance_m) continue;
    const double s = w.translation_weight * d + w.rotation_weight * a;
    if (best.keyframe < 0 || s < best.score) {
      best.keyframe = static_cast<int>(i);
      best.score = s;
      best.distance_m = d;
      best.angle_rad = a;
    }
  }
  return best;
}

Result<cv::Mat> LoadKeyframeImage(const Keyframe& k) {
  return map::ReadKeyframeRgb(k.image_path, k.camera, k.what);
}

}  // namespace nerfvins::keyframe
