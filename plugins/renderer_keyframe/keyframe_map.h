// The keyframe-baseline "map": the keyframes of a map folder themselves
// (docs/MAP_FORMAT.md: transforms.json + images/, read by the SDK's map folder
// library, nerfvins/sdk/map_folder.h). Rendering a pose returns the stored
// keyframe that best matches it, the classical baseline the NeRF-VINS paper
// compares its radiance-field renderer against.
//
// Selection score of keyframe k for an asked pose T_map_render (smaller is
// better):
//   score_k = translation_weight * |p_k - p|            (metres)
//           + rotation_weight    * angle(z_k, z)         (radians)
// with p the camera centres and z = R_map_cam * (0, 0, 1) the optical axes.
// Keyframes with angle(z_k, z) > max_angle or |p_k - p| > max_distance (when
// > 0) are never chosen. Ties go to the lower index.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::keyframe {

struct Keyframe {
  int index = 0;             ///< position in transforms.json's frames
  std::string what;          ///< "<map>/transforms.json: frames[i]" (for messages)
  std::string file_path;     ///< as written (relative to the map folder)
  std::string image_path;    ///< absolute / resolved path
  int64_t timestamp_ns = 0;  ///< 0 if absent
  SE3d T_map_cam;            ///< OpenCV camera axes
  Camera camera;
};

struct KeyframeMap {
  std::string map_dir;
  std::vector<Keyframe> keyframes;
};

/// Reads <map_dir>/transforms.json (map::ReadTransformsJson) and checks that
/// every image file exists (map::CheckKeyframeImages; images are not
/// decoded). NOT_FOUND for a missing folder; the reader's errors otherwise
/// (they name the file and the JSON key path).
Result<KeyframeMap> LoadKeyframeMap(const std::string& map_dir);

struct SelectionWeights {
  double translation_weight = 1.0;  ///< per metre
  double rotation_weight = 1.0;     ///< per radian between optical axes
  double max_angle_deg = 60.0;      ///< eligibility, degrees in (0, 180]
  double max_distance_m = 0.0;      ///< eligibility, metres; 0 = unlimited
};

struct Selection {
  int keyframe = -1;  ///< index into KeyframeMap::keyframes, -1 if none eligible
  double score = 0.0;
  double distance_m = 0.0;
  double angle_rad = 0.0;
};

/// The best keyframe for T_map_render (see the file comment).
Selection SelectKeyframe(const std::vector<Keyframe>& keyframes, const SE3d& T_map_render,
                         const SelectionWeights& weights);

/// Decodes a keyframe's image as CV_8UC3 R,G,B and checks its size against
/// the keyframe camera (map::ReadKeyframeRgb: DATA_LOSS naming the file).
Result<cv::Mat> LoadKeyframeImage(const Keyframe& keyframe);

}  // namespace nerfvins::keyframe
