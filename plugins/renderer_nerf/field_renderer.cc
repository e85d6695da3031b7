#include "plugins/renderer_nerf/field_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>

#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/cpu_timer.h"
#include "plugins/renderer_nerf/simd_kernels.h"
#include "plugins/renderer_nerf/volume_render.h"

namespace nerfvins::nerf {

namespace {

using Clock = std::chrono::steady_clock;

// Distance along the ray from p to the exit of the axis-aligned cell (cell
// coordinates c, size `size`), as occupancy_grid.cc's marcher computes it.
inline float CellExitDist(const float p[3], const float inv_d[3], const int c[3], float size) {
  float best = std::numeric_limits<float>::max();
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(inv_d[a])) continue;
    const float bound =
        (inv_d[a] > 0.0f ? static_cast<float>(c[a] + 1) : static_cast<float>(c[a])) * size;
    best = std::min(best, (bound - p[a]) * inv_d[a]);
  }
  return std::max(best, 0.0f);
}

inline double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

struct RayState {
  ModelRay ray;
  float t = 0;
  float T = 1;
  float rgb[3] = {0, 0, 0};
  float depth_sum = 0;
  float w_color = 0;  // sum of the weights that got a colour
  bool terminated = false;
  float median = 0;
  bool median_set = false;
  int pixel = 0;
  bool hit = false;
  float sh[kShCoefficients];
};

}  // namespace

struct FieldRenderer::Worker {
  std::vector<RayState> rays;
  std::vector<int> alive, next_alive;
  std::vector<float> pos, ts, dts, sigma;
  std::vector<int> sample_ray;  // ray slot of each sample
  std::vector<int> first;       // first sample of each live ray this round
  std::vector<float> hidden, hidden_sel,
      w_logit;                 // density-MLP hidden layer (all / colour samples)
  std::vector<int> color_idx;  // samples that get a colour
  std::vector<float> color_w;
  EvalBuffers buf;
  RenderTiming timing;
};

std::string RenderTiming::ToString() const {
  char s[512];
  std::snprintf(s, sizeof(s),
                "wall %.2f ms | cpu: march %.2f, encode %.2f, density mlp %.2f, colour mlp %.2f, "
                "composite %.2f, baked %.2f ms"
                " | rays %lld (hit %lld), samples %lld density / %lld colour (%.2f / %.2f per hit "
                "ray), rounds %lld",
                wall_ms, march_ms, encode_ms, density_mlp_ms, color_mlp_ms, composite_ms, lookup_ms,
                static_cast<long long>(rays), static_cast<long long>(rays_hit),
                static_cast<long long>(density_samples), static_cast<long long>(color_samples),
                rays_hit ? double(density_samples) / rays_hit : 0.0,
                rays_hit ? double(color_samples) / rays_hit : 0.0, static_cast<long long>(rounds));
  return s;
}

FieldRenderer::FieldRenderer(ThreadPool* pool) : pool_(pool) {}
FieldRenderer::~FieldRenderer() = default;

Status FieldRenderer::Render(const NerfField& field, const SE3d& T_map_cam, const Camera& camera,
                             const RenderOptions& options, RenderedImage* out,
                             RenderTiming* timing) {
  const auto t_start = Clock::now();
  if (camera.width() <= 0 || camera.height() <= 0)
    return InvalidArgumentError("render: camera has no size (" + std::to_string(camera.width()) +
                                "x" + std::to_string(camera.height()) + ")");
  if (!T_map_cam.p().allFinite() || !T_map_cam.q().coeffs().allFinite())
    return InvalidArgumentError("render: pose is not finite");
  double setup_ms = 0;
  if (!bearings_.Matches(camera)) {
    const auto t0 = Clock::now();
    bearings_ = ComputeBearings(camera);
    setup_ms = Ms(t0, Clock::now());
  }
  const int W = camera.width(), H = camera.height();
  const int num_pixels = W * H;
  out->width = W;
  out->height = H;
  out->rgb.resize(static_cast<size_t>(num_pixels) * 3);
  out->depth.resize(num_pixels);
  out->opacity.resize(num_pixels);

  const int num_threads = pool_->num_threads();
  while (static_cast<int>(workers_.size()) < num_threads)
    workers_.push_back(std::make_unique<Worker>());
  for (auto& w : workers_) w->timing = RenderTiming();

  const int tile = options.tile_rays;
  const int num_tiles = (num_pixels + tile - 1) / tile;
  const Mat3 R = T_map_cam.R();
  const Vec3 origin = T_map_cam.p();
  const Vec3 forward = R.col(2);
  MarchParams mp = field.march_params();
  mp.step_factor = static_cast<float>(options.step_scale);
  const float bg[3] = {static_cast<float>(options.background[0]),
                       static_cast<float>(options.background[1]),
                       static_cast<float>(options.background[2])};
  const float min_T = static_cast<float>(options.min_transmittance);
  const float min_w = static_cast<float>(options.min_color_weight);
  const bool median_mode = options.depth_mode == "median";
  const float min_depth_opacity = static_cast<float>(options.min_depth_opacity);
  const int k_max = options.max_rounds_samples;
  const NerfModel& model = field.model;
  const int E = model.encoding_dim();
  const int D = model.density_out_dim();
  const int C = model.color_in_dim();
  const bool ndc = field.space.is_ndc();

  pool_->ParallelFor(num_tiles, [&](int tile_index, int worker_index) {
    Worker& wk = *workers_[worker_index];
    RenderTiming& tm = wk.timing;
    const int p0 = tile_index * tile;
    const int p1 = std::min(num_pixels, p0 + tile);
    const int n_rays = p1 - p0;
    // Stage times are CPU times of this thread (meaningful on a loaded machine).
    double tt = ThreadCpuMs();

    auto finish = [&](const RayState& r) {
      const int p = r.pixel;
      const float opacity = 1.0f - r.T;
      // Samples below min_color_weight and the transmittance left at early
      // termination get the weighted mean colour of the evaluated samples:
      // C = (sum_evaluated w c) / (sum_evaluated w) * A + T_bg c_bg, with
      // A = 1 - T and T_bg = T, or A = 1 and T_bg = 0 for a terminated ray.
      const float A = r.terminated ? 1.0f : opacity;
      const float T_bg = r.terminated ? 0.0f : r.T;
      const float norm = r.w_color > 0.0f ? A / r.w_color : 0.0f;
      for (int c = 0; c < 3; ++c)
        out->rgb[3 * p + c] = std::min(1.0f, std::max(0.0f, r.rgb[c] * norm + T_bg * bg[c]));
      out->opacity[p] = opacity;
      float depth = 0.0f;
      if (opacity >= min_depth_opacity && opacity > 0.0f)
        depth = median_mode ? (r.median_set ? r.median : 0.0f) : r.depth_sum / opacity;
      out->depth[p] = depth;
    };

    // Ray setup.
    wk.rays.resize(n_rays);
    wk.alive.clear();
    for (int k = 0; k < n_rays; ++k) {
      RayState& r = wk.rays[k];
      r = RayState();
      r.pixel = p0 + k;
      const float* b = bearings_.xyz.data() + 3 * static_cast<size_t>(r.pixel);
      bool ok = std::isfinite(b[0]);
      if (ok) {
        const Vec3 d = R * Vec3(b[0], b[1], b[2]);
        ok = field.space.ToModelRay(origin, d, forward, &r.ray);
        if (ok) {
          r.t = r.ray.t_near;
          // View direction in the map, the colour network's input.
          SphericalHarmonics16(static_cast<float>(d.x()), static_cast<float>(d.y()),
                               static_cast<float>(d.z()), r.sh);
        }
      }
      if (ok) {
        wk.alive.push_back(k);
      } else {
        finish(r);
      }
    }
    tm.rays += n_rays;

    while (!wk.alive.empty()) {
      ++tm.rounds;
      // Samples per live ray this round: more when few rays are left.
      const int k = std::min(k_max, std::max(2, (tile * 4) / static_cast<int>(wk.alive.size())));
      const size_t cap = wk.alive.size() * k;
      if (wk.ts.size() < cap) {
        wk.ts.resize(cap);
        wk.dts.resize(cap);
        wk.sigma.resize(cap);
        wk.sample_ray.resize(cap);
        wk.pos.resize(3 * cap);
        wk.color_w.resize(cap);
        wk.color_idx.resize(cap);
      }
      // March.
      int n = 0;
      std::vector<int>& first = wk.first;
      first.resize(wk.alive.size() + 1);
      for (size_t a = 0; a < wk.alive.size(); ++a) {
        RayState& r = wk.rays[wk.alive[a]];
        first[a] = n;
        const int m = MarchRay(field.occupancy, r.ray.o, r.ray.d, &r.t, r.ray.t_far, mp, k,
                               &wk.ts[n], &wk.dts[n]);
        for (int s = n; s < n + m; ++s) {
          const float t = wk.ts[s];
          wk.pos[3 * s + 0] = r.ray.o.x() + t * r.ray.d.x();
          wk.pos[3 * s + 1] = r.ray.o.y() + t * r.ray.d.y();
          wk.pos[3 * s + 2] = r.ray.o.z() + t * r.ray.d.z();
          wk.sample_ray[s] = static_cast<int>(a);
        }
        if (m > 0) r.hit = true;
        n += m;
      }
      first[wk.alive.size()] = n;
      double t1 = ThreadCpuMs();
      tm.march_ms += t1 - tt;
      tt = t1;

      // Density of all samples.
      wk.buf.Reserve(model, n);
      model.grid().EncodeHalf(wk.pos.data(), n, wk.buf.enc.data(), E);
      t1 = ThreadCpuMs();
      tm.encode_ms += t1 - tt;
      tt = t1;
      // Density MLP in two parts: the hidden layer for every sample, then only
      // the density logit (row 0 of the output layer); the other outputs are
      // computed below for the samples that get a colour.
      const Mlp& dm = model.density_mlp();
      const int Hd = dm.hidden_dim();
      if (wk.hidden.size() < static_cast<size_t>(Hd) * n)
        wk.hidden.resize(static_cast<size_t>(Hd) * n);
      DenseForward(model.density_params(), Hd, E, wk.buf.enc.data(), n, wk.hidden.data(), true);
      const float* W_out = model.density_params() + dm.LayerOffset(1);
      wk.w_logit.resize(Hd);
      for (int k = 0; k < Hd; ++k) wk.w_logit[k] = W_out[static_cast<size_t>(k) * D];
      DenseForward(wk.w_logit.data(), 1, Hd, wk.hidden.data(), n, wk.sigma.data(), false);
      for (int s = 0; s < n; ++s) wk.sigma[s] = model.Sigma(wk.sigma[s]);
      tm.density_samples += n;
      t1 = ThreadCpuMs();
      tm.density_mlp_ms += t1 - tt;
      tt = t1;

      // Transmittance and weights per ray, in sample order.
      int nc = 0;
      wk.next_alive.clear();
      for (size_t a = 0; a < wk.alive.size(); ++a) {
        RayState& r = wk.rays[wk.alive[a]];
        bool done = r.t >= r.ray.t_far || first[a] == first[a + 1];
        for (int s = first[a]; s < first[a + 1]; ++s) {
          const float alpha = 1.0f - std::exp(-wk.sigma[s] * wk.dts[s]);
          const float w = r.T * alpha;
          if (w >= min_w && w > 0.0f) {
            wk.color_idx[nc] = s;
            wk.color_w[nc] = w;
            ++nc;
          }
          if (w > 0.0f) {
            // Depth of the interval's midpoint (the sample stands for [t, t + dt]).
            const float t_mid = wk.ts[s] + 0.5f * wk.dts[s];
            float z;
            if (!ndc) {
              z = r.ray.depth_per_t * t_mid;
            } else {
              z = field.space.SampleDepth(r.ray.o + t_mid * r.ray.d, origin, forward);
            }
            r.depth_sum += w * z;
            r.T -= w;
            if (!r.median_set && r.T < 0.5f) {
              r.median = z;
              r.median_set = true;
            }
          }
          if (r.T < min_T) {
            r.terminated = true;
            done = true;
            break;
          }
        }
        if (!done) wk.next_alive.push_back(wk.alive[a]);
      }
      t1 = ThreadCpuMs();
      tm.composite_ms += t1 - tt;
      tt = t1;

      // Colour of the samples that matter.
      if (nc > 0) {
        // Density-MLP outputs of the colour samples, then the colour input [h ; SH].
        const int Hd = model.density_mlp().hidden_dim();
        if (wk.hidden_sel.size() < static_cast<size_t>(Hd) * nc)
          wk.hidden_sel.resize(static_cast<size_t>(Hd) * nc);
        for (int j = 0; j < nc; ++j) {
          const float* src = wk.hidden.data() + static_cast<size_t>(wk.color_idx[j]) * Hd;
          std::copy(src, src + Hd, wk.hidden_sel.data() + static_cast<size_t>(j) * Hd);
        }
        DenseForward(model.density_params() + model.density_mlp().LayerOffset(1), D, Hd,
                     wk.hidden_sel.data(), nc, wk.buf.dens_out.data(), false);
        float* cin = wk.buf.color_in.data();
        for (int j = 0; j < nc; ++j) {
          const int s = wk.color_idx[j];
          float* dst = cin + static_cast<size_t>(j) * C;
          const float* src = wk.buf.dens_out.data() + static_cast<size_t>(j) * D;
          std::copy(src, src + D, dst);
          const RayState& r = wk.rays[wk.alive[wk.sample_ray[s]]];
          std::copy(r.sh, r.sh + kShCoefficients, dst + D);
        }
        model.color_mlp().Forward(model.color_params(), cin, nc, wk.buf.rgb.data(),
                                  wk.buf.scratch.data());
        for (int j = 0; j < nc; ++j) {
          const int s = wk.color_idx[j];
          RayState& r = wk.rays[wk.alive[wk.sample_ray[s]]];
          const float w = wk.color_w[j];
          r.w_color += w;
          for (int c = 0; c < 3; ++c) {
            const float logit = wk.buf.rgb[3 * static_cast<size_t>(j) + c];
            r.rgb[c] += w / (1.0f + std::exp(-logit));
          }
        }
        tm.color_samples += nc;
      }
      t1 = ThreadCpuMs();
      tm.color_mlp_ms += t1 - tt;
      tt = t1;

      // Finish the rays that ended this round.
      size_t j = 0;
      for (size_t a = 0; a < wk.alive.size(); ++a) {
        const int slot = wk.alive[a];
        if (j < wk.next_alive.size() && wk.next_alive[j] == slot) {
          ++j;
          continue;
        }
        RayState& r = wk.rays[slot];
        if (r.hit) ++tm.rays_hit;
        finish(r);
      }
      wk.alive.swap(wk.next_alive);
      t1 = ThreadCpuMs();
      tm.composite_ms += t1 - tt;
      tt = t1;
    }
  });

  RenderTiming total;
  for (int i = 0; i < num_threads; ++i) {
    const RenderTiming& t = workers_[i]->timing;
    total.march_ms += t.march_ms;
    total.encode_ms += t.encode_ms;
    total.density_mlp_ms += t.density_mlp_ms;
    total.color_mlp_ms += t.color_mlp_ms;
    total.composite_ms += t.composite_ms;
    total.lookup_ms += t.lookup_ms;
    total.rays += t.rays;
    total.rays_hit += t.rays_hit;
    total.density_samples += t.density_samples;
    total.color_samples += t.color_samples;
    total.rounds += t.rounds;
  }
  total.setup_ms = setup_ms;
  total.wall_ms = Ms(t_start, Clock::now());
  if (options.log_timing)
    std::fprintf(stderr, "[nerf] render %dx%d: %s\n", W, H, total.ToString().c_str());
  if (timing) *timing = total;
  return Status::Ok();
}

Status FieldRenderer::RenderBaked(const BakedField& baked, const SE3d& T_map_cam,
                                  const Camera& camera, const RenderOptions& options,
                                  RenderedImage* out, RenderTiming* timing) {
  const auto t_start = Clock::now();
  if (camera.width() <= 0 || camera.height() <= 0)
    return InvalidArgumentError("render: camera has no size (" + std::to_string(camera.width()) +
                                "x" + std::to_string(camera.height()) + ")");
  if (!T_map_cam.p().allFinite() || !T_map_cam.q().coeffs().allFinite())
    return InvalidArgumentError("render: pose is not finite");
  double setup_ms = 0;
  if (!bearings_.Matches(camera)) {
    const auto t0 = Clock::now();
    bearings_ = ComputeBearings(camera);
    setup_ms = Ms(t0, Clock::now());
  }
  const int W = camera.width(), H = camera.height();
  const int num_pixels = W * H;
  out->width = W;
  out->height = H;
  out->rgb.resize(static_cast<size_t>(num_pixels) * 3);
  out->depth.resize(num_pixels);
  out->opacity.resize(num_pixels);
  const int num_threads = pool_->num_threads();
  while (static_cast<int>(workers_.size()) < num_threads)
    workers_.push_back(std::make_unique<Worker>());
  for (auto& w : workers_) w->timing = RenderTiming();

  // Square tiles of about tile_rays pixels: neighbouring rays cross the same
  // bricks, so a square tile reuses more of them from the cache than a strip.
  const int side =
      std::max(4, static_cast<int>(std::lround(std::sqrt(static_cast<double>(options.tile_rays)))));
  const int tiles_x = (W + side - 1) / side, tiles_y = (H + side - 1) / side;
  const int num_tiles = tiles_x * tiles_y;
  const Mat3 R = T_map_cam.R();
  const Vec3 origin = T_map_cam.p();
  const Vec3 forward = R.col(2);
  const MarchParams& mp = baked.march_params();
  const SceneSpace& space = baked.space();
  const OccupancyGrid& grid = baked.occupancy();
  const float bg[3] = {static_cast<float>(options.background[0]),
                       static_cast<float>(options.background[1]),
                       static_cast<float>(options.background[2])};
  const float min_T = static_cast<float>(options.min_transmittance);
  const bool median_mode = options.depth_mode == "median";
  const float min_depth_opacity = static_cast<float>(options.min_depth_opacity);
  const bool ndc = space.is_ndc();
  const int Rg = grid.resolution();
  const float Rf = static_cast<float>(Rg);
  const float cell = 1.0f / Rf;
  const float block = cell * OccupancyGrid::kBlock;
  const float eps = 1e-4f * cell;  // skips land a hair past the boundary (as MarchRay)
  const float Sf = static_cast<float>(baked.subdivision());

  pool_->ParallelFor(num_tiles, [&](int tile_index, int worker_index) {
    RenderTiming& tm = workers_[worker_index]->timing;
    const double t0 = ThreadCpuMs();
    const int x0 = (tile_index % tiles_x) * side, y0 = (tile_index / tiles_x) * side;
    const int x1 = std::min(W, x0 + side), y1 = std::min(H, y0 + side);
    int64_t samples = 0, hit = 0;
    for (int p_idx = 0; p_idx < (x1 - x0) * (y1 - y0); ++p_idx) {
      const int p = (y0 + p_idx / (x1 - x0)) * W + x0 + p_idx % (x1 - x0);
      float T = 1.0f, rgb[3] = {0, 0, 0}, depth_sum = 0.0f, median = 0.0f;
      bool median_set = false, terminated = false, any = false;
      const float* bdir = bearings_.xyz.data() + 3 * static_cast<size_t>(p);
      ModelRay ray;
      if (std::isfinite(bdir[0])) {
        const Vec3 d = R * Vec3(bdir[0], bdir[1], bdir[2]);
        if (space.ToModelRay(origin, d, forward, &ray)) {
          // The marching of MarchRay (same sample positions), fused with the
          // brick lookups: one brick per occupied cell for all its samples.
          const float inv_d[3] = {1.0f / ray.d.x(), 1.0f / ray.d.y(), 1.0f / ray.d.z()};
          float t = ray.t_near;
          while (t < ray.t_far && !terminated) {
            const float p[3] = {ray.o.x() + t * ray.d.x(), ray.o.y() + t * ray.d.y(),
                                ray.o.z() + t * ray.d.z()};
            int c[3];
            for (int a = 0; a < 3; ++a)
              c[a] = std::min(std::max(static_cast<int>(p[a] * Rf), 0), Rg - 1);
            const int bc[3] = {c[0] / OccupancyGrid::kBlock, c[1] / OccupancyGrid::kBlock,
                               c[2] / OccupancyGrid::kBlock};
            if (!grid.BlockOccupied(bc[0], bc[1], bc[2])) {
              t += CellExitDist(p, inv_d, bc, block) + eps;
              continue;
            }
            const float exit = t + CellExitDist(p, inv_d, c, cell);
            const int idx = grid.CellIndex(c[0], c[1], c[2]);
            const BakedVertex* v = grid.Occupied(idx) ? baked.Brick(idx) : nullptr;
            if (v == nullptr) {
              t = exit + eps;
              continue;
            }
            any = true;
            const float c0[3] = {static_cast<float>(c[0]), static_cast<float>(c[1]),
                                 static_cast<float>(c[2])};
            do {
              const float dt = mp.StepAt(t);
              ++samples;
              const float u[3] = {((ray.o.x() + t * ray.d.x()) * Rf - c0[0]) * Sf,
                                  ((ray.o.y() + t * ray.d.y()) * Rf - c0[1]) * Sf,
                                  ((ray.o.z() + t * ray.d.z()) * Rf - c0[2]) * Sf};
              float sigma, col[3];
              baked.SampleBrick(v, u, &sigma, col);
              if (sigma > 0.0f) {
                const float alpha = 1.0f - std::exp(-sigma * dt);
                const float w = T * alpha;
                rgb[0] += w * col[0];
                rgb[1] += w * col[1];
                rgb[2] += w * col[2];
                const float t_mid = t + 0.5f * dt;
                const float z = ndc ? space.SampleDepth(ray.o + t_mid * ray.d, origin, forward)
                                    : ray.depth_per_t * t_mid;
                depth_sum += w * z;
                T -= w;
                if (!median_set && T < 0.5f) {
                  median = z;
                  median_set = true;
                }
                if (T < min_T) terminated = true;
              }
              t += dt;
            } while (t < exit && t < ray.t_far && !terminated);
          }
        }
      }
      hit += any;
      // As Render: a terminated ray gets its colour normalized to full opacity.
      const float opacity = 1.0f - T;
      const float A = terminated ? 1.0f : opacity;
      const float T_bg = terminated ? 0.0f : T;
      const float norm = opacity > 0.0f ? A / opacity : 0.0f;
      for (int c = 0; c < 3; ++c)
        out->rgb[3 * p + c] = std::min(1.0f, std::max(0.0f, rgb[c] * norm + T_bg * bg[c]));
      out->opacity[p] = opacity;
      float depth = 0.0f;
      if (opacity >= min_depth_opacity && opacity > 0.0f)
        depth = median_mode ? (median_set ? median : 0.0f) : depth_sum / opacity;
      out->depth[p] = depth;
    }
    tm.rays += (x1 - x0) * (y1 - y0);
    tm.rays_hit += hit;
    tm.density_samples += samples;
    tm.color_samples += samples;
    tm.lookup_ms += ThreadCpuMs() - t0;
  });

  RenderTiming total;
  for (int i = 0; i < num_threads; ++i) {
    const RenderTiming& t = workers_[i]->timing;
    total.lookup_ms += t.lookup_ms;
    total.rays += t.rays;
    total.rays_hit += t.rays_hit;
    total.density_samples += t.density_samples;
    total.color_samples += t.color_samples;
  }
  total.setup_ms = setup_ms;
  total.wall_ms = Ms(t_start, Clock::now());
  if (options.log_timing)
    std::fprintf(stderr, "[nerf] baked render %dx%d: %s\n", W, H, total.ToString().c_str());
  if (timing) *timing = total;
  return Status::Ok();
}

}  // namespace nerfvins::nerf
