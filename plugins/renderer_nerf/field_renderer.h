// Renders a NerfField from a camera pose: one ray per pixel centre (through
// the camera model, distortion included), marched through the occupancy
// grid, composited front to back (volume_render.h) with early termination.
//
// Rays are processed in tiles (one task of the thread pool each). Within a
// tile the live rays advance in rounds: every live ray emits up to k samples
// in occupied cells, the density network runs on the whole batch of samples
// (matrix products over many rays), the samples are composited per ray in
// order, and the colour network then runs only on the samples whose weight
// w_i = T_i alpha_i reaches render.min_color_weight. Rays end when
// T < render.min_transmittance or when they leave the field. The weight of the
// skipped samples (and the transmittance left at early termination) is given
// the weighted mean colour of the evaluated samples, i.e.
//     C = (sum_eval w_i c_i) / (sum_eval w_i) * A + T_bg c_bg
// with A = 1 - T, T_bg = T for a ray that left the field and A = 1, T_bg = 0
// for a terminated one, so raising the thresholds trades accuracy for speed
// without darkening the image.
//
// Outputs per pixel: RGB in [0, 1], the z-depth along the camera axis in map
// metres ("expected": sum w z / opacity; "median": z where T crosses 0.5; 0
// where the opacity is below render.min_depth_opacity), and the opacity.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/nerf_model.h"
#include "plugins/renderer_nerf/nerf_options.h"

namespace nerfvins::nerf {

class BakedField;

/// Where the time of one render went. Stage times are CPU milliseconds of the
/// worker threads (CLOCK_THREAD_CPUTIME_ID), summed over threads; wall_ms is
/// the elapsed time of the call.
struct RenderTiming {
  double wall_ms = 0;
  double setup_ms = 0;        ///< bearing table (only when the camera changed)
  double march_ms = 0;        ///< ray setup + occupancy-grid marching
  double encode_ms = 0;       ///< hash encoding
  double density_mlp_ms = 0;  ///< density network
  double color_mlp_ms = 0;    ///< colour network (+ its input assembly)
  double composite_ms = 0;    ///< compositing and output
  double lookup_ms = 0;       ///< baked mode: brick lookups + trilinear interpolation
  int64_t rays = 0;
  int64_t rays_hit = 0;         ///< rays that met at least one occupied cell
  int64_t density_samples = 0;  ///< samples through the density network
  int64_t color_samples = 0;    ///< samples through the colour network
  int64_t rounds = 0;           ///< marching rounds summed over tiles
  std::string ToString() const;
};

struct RenderedImage {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;      ///< 3 w h, row-major, R G B in [0, 1]
  std::vector<float> depth;    ///< w h, map metres along the camera z axis, 0 = unknown
  std::vector<float> opacity;  ///< w h, 1 - T_end
};

class FieldRenderer {
 public:
  explicit FieldRenderer(ThreadPool* pool);
  ~FieldRenderer();

  /// Renders `field` as seen by `camera` at T_map_cam (OpenCV camera axes).
  Status Render(const NerfField& field, const SE3d& T_map_cam, const Camera& camera,
                const RenderOptions& options, RenderedImage* out, RenderTiming* timing = nullptr);

  /// Renders the baked copy of a field (baked_field.h): the same rays,
  /// marching, compositing and outputs as Render, with the density and colour
  /// of each sample interpolated from the bricks instead of the networks.
  Status RenderBaked(const BakedField& baked, const SE3d& T_map_cam, const Camera& camera,
                     const RenderOptions& options, RenderedImage* out,
                     RenderTiming* timing = nullptr);

 private:
  struct Worker;
  ThreadPool* pool_;
  BearingTable bearings_;
  std::vector<std::unique_ptr<Worker>> workers_;
};

}  // namespace nerfvins::nerf
