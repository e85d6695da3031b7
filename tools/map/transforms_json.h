// transforms.json of a map folder (docs/MAP_FORMAT.md), the instant-ngp /
// nerfstudio convention:
//   transform_matrix = T_map_cam * diag(1, -1, -1, 1)
// i.e. camera-to-map with OpenGL camera axes (x right, y up, z backwards),
// from our T_map_cam with OpenCV axes (x right, y down, z forward).
// Top-level intrinsics: camera_model ("OPENCV" radtan, "OPENCV_FISHEYE"
// equidistant, "PINHOLE"), fl_x, fl_y, cx, cy, w, h and k1 k2 p1 p2 | k1..k4;
// pixel centres at integer coordinates. Frames: file_path, transform_matrix
// (4 rows of 4), timestamp_ns, index. Optional scene bounds
// "nerfvins_scene_bounds": {"min": [x, y, z], "max": [x, y, z]} in map metres.
//
// Doubles are written with 17 significant digits, so pose -> JSON -> pose
// round-trips to the last bit of the matrix (the quaternion to ~1e-16).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::map {

struct MapFrame {
  int index = 0;
  std::string file_path;     ///< relative to the map folder, e.g. images/000012.png
  int64_t timestamp_ns = 0;  ///< t_cam of the source image
  SE3d T_map_cam;            ///< OpenCV camera axes
};

struct SceneBounds {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
};

struct TransformsJson {
  Camera camera;  ///< one camera for all frames
  std::vector<MapFrame> frames;
  std::optional<SceneBounds> bounds;
};

/// The OpenGL camera-to-map matrix of T_map_cam, and back. PoseFromGlMatrix
/// fails unless the rotation block is orthonormal with det +1 (1e-6) and the
/// last row is (0, 0, 0, 1).
Mat4 GlMatrixFromPose(const SE3d& T_map_cam);
Result<SE3d> PoseFromGlMatrix(const Mat4& transform_matrix);

/// "OPENCV" | "OPENCV_FISHEYE" | "PINHOLE" for a distortion model.
const char* CameraModelName(DistortionModel model);

Status WriteTransformsJson(const std::string& path, const TransformsJson& transforms);

/// Reads a file written by WriteTransformsJson (or another tool following the
/// convention with top-level intrinsics). Errors name the file and key path.
Result<TransformsJson> ReadTransformsJson(const std::string& path);

}  // namespace nerfvins::map
