// A small analytic test scene for the radiance field: a textured room
// (4 x 4 x 2.5 m, z up) with a table (a box) carrying a sphere and a cube,
// rendered by exact ray casting with view-independent Lambertian shading.
// Cameras orbit the table looking at it, so they look inward as in a mapping
// run. Used by the tests and the benchmarks (not part of the plugin).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/keyframes.h"

namespace nerfvins::nerf {

struct SyntheticSceneOptions {
  int width = 64;
  int height = 48;
  int frames = 40;
  double hfov_deg = 75.0;
  double orbit_radius = 1.6;   ///< m, around the table centre
  double orbit_height = 1.35;  ///< m above the floor
  bool distortion = true;      ///< radtan k1 = -0.05, k2 = 0.01 (images are distorted)
  bool write_bounds = true;    ///< nerfvins_scene_bounds = the room box in transforms.json
};

/// Camera and poses of the orbit (frame i of n).
Camera SyntheticCamera(const SyntheticSceneOptions& o);
SE3d SyntheticPose(const SyntheticSceneOptions& o, int i);

/// Ray casts the scene: RGB (CV_8UC3, R G B order; the mean of
/// supersample x supersample rays spread over the pixel, i.e. anti-aliased
/// like a real camera) and z-depth (CV_32F) of the pixel centre.
void RenderSynthetic(const SE3d& T_map_cam, const Camera& camera, cv::Mat* rgb,
                     cv::Mat* depth = nullptr, int supersample = 3);

/// Writes <dir>/images/%06d.png and <dir>/transforms.json.
Status WriteSyntheticMap(const std::string& dir, const SyntheticSceneOptions& o);

/// The room box (the scene bounds).
void SyntheticBounds(Vec3* bounds_min, Vec3* bounds_max);

}  // namespace nerfvins::nerf
