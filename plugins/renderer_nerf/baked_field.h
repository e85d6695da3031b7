// A baked copy of a trained field for fast rendering (render.mode = baked),
// after Hedman et al., "Baking Neural Radiance Fields for Real-Time View
// Synthesis" (SNeRG), ICCV 2021: density and a diffuse colour are computed
// once on a fine grid over the occupied cells, and rendering marches that
// sparse grid with trilinear interpolation instead of running the networks.
//
// Layout: every occupied cell of the occupancy grid (R^3 cells over the model
// cube) becomes a brick of S^3 fine voxels (S = render.bake_subdivision), i.e.
// a fine grid of resolution R S where occupied. A brick stores the values at
// its own (S+1)^3 vertices (the faces shared with a neighbour are stored in
// both, with identical values, so interpolation never leaves the brick):
//   sigma  the density of the field at the vertex (model units^-1), float;
//   rgb    the colour the networks give at the vertex for the view direction
//          along the density gradient (looking head-on into the surface; for
//          ndc spaces the reference camera's axis), 8 bits per channel.
// A brick whose largest vertex density gives an opacity below
// render.bake_min_alpha over one render step is dropped, and its cell is
// cleared in the baked occupancy grid (the marcher then skips it).
//
// Sampling at a model point p: sigma is interpolated trilinearly; the colour
// is the density-weighted trilinear mean sum(w_i sigma_i c_i) / sum(w_i sigma_i)
// (so the colour of a surface does not bleed into the empty vertices next to
// it). The exact field evaluates the colour network per sample with the true
// view direction; the baked colour is view-independent, which is what limits
// its agreement with the exact render on specular surfaces.
#pragma once

#include <cstdint>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_nerf/nerf_model.h"

namespace nerfvins::nerf {

struct BakedVertex {
  float sigma = 0.0f;
  uint8_t rgb[3] = {0, 0, 0};
  uint8_t pad = 0;
};

struct BakeStats {
  int cells_in = 0;     ///< occupied cells of the trained grid
  int cells_baked = 0;  ///< cells that passed the pre-pass and were baked
  int bricks = 0;       ///< bricks kept
  int subdivision = 0;
  double seconds = 0;  ///< wall time of the bake
  size_t bytes = 0;    ///< brick storage
};

class BakedField {
 public:
  BakedField() = default;

  /// Bakes `field` (its occupancy grid as it is now) with S = subdivision in
  /// [1, 8]; bricks below min_alpha over one step of step_scale x the trained
  /// step are dropped. If the bricks of the cells that pass the pre-pass
  /// would take more than max_mb MiB, the largest subdivision that fits is
  /// used instead (RESOURCE_EXHAUSTED if not even 1 fits).
  static Result<BakedField> Bake(const NerfField& field, int subdivision, double min_alpha,
                                 double step_scale, ThreadPool* pool, double max_mb = 512);

  const SceneSpace& space() const { return space_; }
  const OccupancyGrid& occupancy() const { return occupancy_; }
  const MarchParams& march_params() const { return march_; }
  int subdivision() const { return S_; }
  const BakeStats& stats() const { return stats_; }

  /// The (S+1)^3 vertices of the brick of a cell (x + S1 (y + S1 z) with
  /// S1 = S + 1), or nullptr where the cell has no brick.
  const BakedVertex* Brick(int cell) const {
    const int32_t b = brick_of_cell_[cell];
    return b < 0 ? nullptr : vertices_.data() + static_cast<size_t>(b) * V3_;
  }

  /// Density and colour at local brick coordinates u in [0, S]^3 of brick v.
  void SampleBrick(const BakedVertex* v, const float u[3], float* sigma, float rgb[3]) const {
    int i[3];
    float f[3];
    for (int a = 0; a < 3; ++a) {
      float ua = u[a] < 0.0f ? 0.0f : u[a];
      int ia = static_cast<int>(ua);
      if (ia > S_ - 1) ia = S_ - 1;
      i[a] = ia;
      f[a] = ua - static_cast<float>(ia);
      f[a] = f[a] > 1.0f ? 1.0f : f[a];
    }
    const BakedVertex* v0 = v + i[0] + V_ * (i[1] + V_ * i[2]);
    const int dy = V_, dz = V_ * V_;
    const BakedVertex* corner[8] = {v0,      v0 + 1,      v0 + dy,      v0 + dy + 1,
                                    v0 + dz, v0 + dz + 1, v0 + dz + dy, v0 + dz + dy + 1};
    const float wx[2] = {1.0f - f[0], f[0]}, wy[2] = {1.0f - f[1], f[1]},
                wz[2] = {1.0f - f[2], f[2]};
    float s = 0.0f, r = 0.0f, g = 0.0f, bl = 0.0f;
    for (int k = 0; k < 8; ++k) {
      const float w = wx[k & 1] * wy[(k >> 1) & 1] * wz[(k >> 2) & 1] * corner[k]->sigma;
      s += w;
      r += w * corner[k]->rgb[0];
      g += w * corner[k]->rgb[1];
      bl += w * corner[k]->rgb[2];
    }
    *sigma = s;
    const float inv = s > 0.0f ? 1.0f / (255.0f * s) : 0.0f;
    rgb[0] = r * inv;
    rgb[1] = g * inv;
    rgb[2] = bl * inv;
  }

  /// Density and colour (in [0, 1]) at model point p (inside the cube).
  /// Returns false (nothing written) where no brick covers p.
  bool Sample(const float p[3], float* sigma, float rgb[3]) const {
    const int R = occupancy_.resolution();
    const float Rf = static_cast<float>(R);
    int c[3];
    float u[3];
    for (int a = 0; a < 3; ++a) {
      const float q = p[a] * Rf;
      int ci = static_cast<int>(q);
      ci = ci < 0 ? 0 : (ci > R - 1 ? R - 1 : ci);
      c[a] = ci;
      float ua = (q - static_cast<float>(ci)) * static_cast<float>(S_);
      ua = ua < 0.0f ? 0.0f : (ua > static_cast<float>(S_) ? static_cast<float>(S_) : ua);
      u[a] = ua;
    }
    const BakedVertex* v = Brick(c[0] + R * (c[1] + R * c[2]));
    if (v == nullptr) return false;
    SampleBrick(v, u, sigma, rgb);
    return true;
  }

 private:
  SceneSpace space_;
  OccupancyGrid occupancy_;
  MarchParams march_;
  int S_ = 0, V_ = 0, V3_ = 0;
  std::vector<int32_t> brick_of_cell_;
  std::vector<BakedVertex> vertices_;
  BakeStats stats_;
};

}  // namespace nerfvins::nerf
