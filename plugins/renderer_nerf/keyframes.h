// Keyframes of a map folder for training and evaluation: <map_dir>/transforms.json
// (docs/MAP_FORMAT.md), read by the SDK's map folder library
// (nerfvins/sdk/map_folder.h: instant-ngp / nerfstudio convention, per-frame
// intrinsics over the top-level ones), and the images it references.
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

/// Reads <map_dir>/transforms.json (map::ReadTransformsJson) and, if
/// load_images, every image (map::ReadKeyframeRgb), checking that each image
/// exists, decodes and has the size of its camera. The radiance field also
/// needs scene bounds with a positive extent on every axis when they are
/// given. Errors name the file and the JSON key ("<map>/transforms.json:
/// frames[3].transform_matrix: ...").
Result<KeyframeSet> LoadKeyframes(const std::string& map_dir, bool load_images = true);

/// Writes transforms.json for keyframes (map::WriteTransformsJson; images are
/// not written): the first keyframe's camera at the top level, the others'
/// per frame where they differ. Used by the synthetic test scenes and the LLFF
/// converter.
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
