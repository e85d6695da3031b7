// CPU rasterizer of textured triangle scenes through a distorted camera.
//
// Exact distortion. Every output pixel (u, v) is rendered along its own ray
// d = (x, y, 1) in the camera frame, where (x, y) = UndistortToNormalized(u, v)
// (nerfvins/sdk/camera.h), computed once per camera and cached. Triangles
// are rasterized in the normalized image plane, where straight 3-D edges stay
// straight, by testing each pixel's (x, y) against the triangle's edges; so a
// world point p appears exactly where Camera::Project(p) puts it.
//
// Per triangle with camera-frame corners P0, P1, P2 (after near clipping,
// z >= near) the setup computes (homogeneous rasterization, Olano & Greer
// 1997, in the z = 1 plane):
//     c_i = P_j x P_k   (i, j, k cyclic),   n = c_0 + c_1 + c_2,   D = P_0 . c_0
// For a ray d = (x, y, 1):
//     e_i(d) = c_i . d        edge functions; d hits the triangle iff all
//                             e_i have the sign of D
//     lambda_i = e_i / (n . d)   perspective-correct barycentrics of the hit
//     z = D / (n . d)         depth along the camera z axis (1/z is affine in
//                             x, y, so the z-buffer stores w = (n . d) / D)
// Texture coordinates are interpolated with lambda_i; their screen
// derivatives follow from d lambda_i / d(x, y) = (c_i,xy - lambda_i n_xy) /
// (n . d) and the cached Jacobian d(x, y) / d(u, v) of the undistortion, and
// give the mip level (texture.h). Shading (SCENE_FORMAT.md) is the scene's
// per-triangle Lambert factor (lighting.model: flat), or per pixel from the
// scene's lights with shadow maps in linear light (lighting.model: lights,
// lighting.h): the pixel's surface point is z (x, y, 1) in the camera frame.
//
// Parallel pipeline (ThreadPool): transform vertices; set up + clip + bin
// triangles into 8x8-pixel tiles (a triangle goes to a tile when its
// normalized bounding box overlaps the tile's and no edge excludes the tile's
// box); then per tile a z-buffer pass stores the nearest triangle per pixel
// (ties broken by triangle index, so the image does not depend on the thread
// count) and a deferred pass shades each pixel once.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_mesh/scene.h"
#include "plugins/renderer_mesh/texture.h"

namespace nerfvins::mesh {

struct RenderSettings {
  double near_m = 0.01;  ///< near clipping plane, metres along the camera z axis
  TextureFilter filter = TextureFilter::kTrilinear;
  float lod_bias = 0.0f;  ///< added to the mip level (negative = sharper)
};

/// Output buffers, reused between frames.
struct RenderBuffers {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  ///< width*height*3, R,G,B, row-major
  std::vector<float> depth;  ///< width*height, z in metres, 0 where nothing is hit
};

struct RenderStats {
  int triangles = 0;           ///< scene triangles
  int setup_triangles = 0;     ///< after culling + near clipping
  int64_t bin_entries = 0;     ///< triangle-tile pairs rasterized
  int invalid_pixels = 0;      ///< pixels whose ray the camera model cannot undistort
  bool camera_cached = false;  ///< the camera's rays came from the cache
  double camera_ms = 0;        ///< building the per-camera ray cache (~0 when cached)
  double setup_ms = 0;         ///< vertex transform + triangle setup + binning
  double raster_ms = 0;        ///< z-buffer + shading of all tiles
};

/// A fast log2 approximation used for the mip level (|error| < 1e-4 for x in
/// [1e-30, 1e30]; returns -100 for x <= 1e-30).
float FastLog2(float x);

class Rasterizer {
 public:
  static constexpr int kTile = 8;  ///< tile side in pixels

  Rasterizer();
  ~Rasterizer();
  Rasterizer(const Rasterizer&) = delete;
  Rasterizer& operator=(const Rasterizer&) = delete;

  /// Renders `scene` from T_world_cam (OpenCV camera axes) through `camera`.
  Status Render(const Scene& scene, const SE3d& T_world_cam, const Camera& camera,
                const RenderSettings& settings, ThreadPool& pool, RenderBuffers* out);

  const RenderStats& last_stats() const { return stats_; }

 private:
  struct CameraRays;
  struct SetupTri;
  const CameraRays& PrepareCamera(const Camera& camera, ThreadPool& pool);

  /// Ray caches of the most recently used cameras (front = newest; a camera
  /// is rebuilt only when it is not among the last kCameraCacheSize).
  static constexpr size_t kCameraCacheSize = 4;
  std::vector<std::unique_ptr<CameraRays>> rays_;
  std::vector<Vec3> cam_vertices_;
  std::vector<SetupTri> setup_;
  std::vector<uint8_t> setup_valid_;
  /// bins_[thread][tile] = slots of the triangles to rasterize there.
  std::vector<std::vector<std::vector<uint32_t>>> bins_;
  std::vector<int> setup_count_;  // per thread
  RenderStats stats_;
};

}  // namespace nerfvins::mesh
