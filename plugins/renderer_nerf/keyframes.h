// Keyframes of a map folder: <map_dir>/transforms.json (docs/MAP_FORMAT.md)
// and the images it references.
//
// transforms.json follows the instant-ngp / nerfstudio convention:
// `transform_matrix` is camera-to-map with OpenGL camera axes, so
//     T_map_cam (OpenCV axes) = transform_matrix * diag(1, -1, -1, 1).
// Intrinsics (fl_x, fl_y, cx, cy, w, h, camera_model, k1 k2 p1 p2 | k1..k4)
// are read at the top level and may be overridden per frame.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::nerf {

struct Keyframe {
  int index = 0;             ///< position in transforms.json's frames
  std::string file_path;     ///< as written in transforms.json (relative to the map folder)
  int64_t timestamp_ns = 0;  ///< 0 if absent
  SE3d T_map_cam;            ///< OpenCV camera axes
  Camera camera;
  cv::Mat rgb;  ///< CV_8UC3 in R, G, B order (empty if images were not loaded)
};

struct KeyframeSet {
  std::string map_dir;
  std::vector<Keyframe> frames;
  bool has_scene_bounds = false;  ///< transforms.json had nerfvins_scene_bounds
  Vec3 scene_bounds_min = Vec3::Zero();
  Vec3 scene_bounds_max = Vec3::Zero();
};

/// Reads <map_dir>/transforms.json and (if load_images) every image, checking
/// that each image exists, decodes and has the size of its camera. Errors name
/// the file and the JSON key ("transforms.json: frames[3].transform_matrix: ...").
Result<KeyframeSet> LoadKeyframes(const std::string& map_dir, bool load_images = true);

/// Writes transforms.json for keyframes (images are not written). Used by the
/// synthetic test scenes and the LLFF converter.
Status WriteTransformsJson(const std::string& path, const std::vector<Keyframe>& frames,
                           const Vec3* bounds_min = nullptr, const Vec3* bounds_max = nullptr);

/// Unit bearing (camera frame, OpenCV axes) of every pixel centre of a camera,
/// row-major, 3 floats per pixel; NaN where the camera cannot unproject the pixel.
struct BearingTable {
  Camera camera;
  std::vector<float> xyz;
  bool Matches(const Camera& c) const;
};
BearingTable ComputeBearings(const Camera& camera);

}  // namespace nerfvins::nerf
