#include "plugins/renderer_nerf/baked_field.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "plugins/renderer_nerf/simd_kernels.h"

namespace nerfvins::nerf {

namespace {

// Result of baking one task's cells (assembled in task order).
struct TaskOut {
  std::vector<int> cells;             // kept cells
  std::vector<BakedVertex> vertices;  // V^3 per kept cell
};

}  // namespace

Result<BakedField> BakedField::Bake(const NerfField& field, int subdivision, double min_alpha,
                                    double step_scale, ThreadPool* pool, double max_mb) {
  if (subdivision < 1 || subdivision > 8)
    return InvalidArgumentError("render.bake_subdivision must be in [1, 8], got " +
                                std::to_string(subdivision));
  if (!(min_alpha >= 0.0 && min_alpha < 1.0))
    return InvalidArgumentError("render.bake_min_alpha must be in [0, 1), got " +
                                std::to_string(min_alpha));
  if (pool == nullptr) return InvalidArgumentError("bake: no thread pool");
  const auto t_start = std::chrono::steady_clock::now();
  BakedField b;
  b.space_ = field.space;
  b.occupancy_ = field.occupancy;
  b.march_ = field.march_params();
  b.march_.step_factor = static_cast<float>(step_scale);
  const int R = field.occupancy.resolution();
  const NerfModel& model = field.model;
  const int E = model.encoding_dim(), D = model.density_out_dim(), C = model.color_in_dim();
  const float logit_max = static_cast<float>(model.options().density_logit_max);
  // A brick is dropped when even its densest vertex is nearly transparent over one render step.
  const float dt = b.march_.StepAt(0.0f);
  float sigma_min = min_alpha > 0.0 ? static_cast<float>(-std::log(1.0 - min_alpha) / dt) : 0.0f;
  {
    // Capped by the mean density estimate of the occupied cells (as the
    // occupancy grid's own threshold): a barely trained field, all fog, keeps
    // its densest cells instead of baking to nothing. A trained field's mean
    // is far above the cut (surfaces are dense), so the cap does not apply.
    double sum = 0;
    int count = 0;
    for (int i = 0; i < field.occupancy.num_cells(); ++i)
      if (field.occupancy.Occupied(i)) {
        sum += field.occupancy.density()[i];
        ++count;
      }
    if (count > 0) sigma_min = std::min(sigma_min, static_cast<float>(sum / count));
  }

  // View direction (map frame) for the colour of a vertex whose density has no gradient.
  const bool ndc = field.space.is_ndc();
  Eigen::Vector3f ndc_forward = Eigen::Vector3f::UnitZ();
  if (ndc) ndc_forward = field.space.T_map_ref().R().col(2).cast<float>();

  std::vector<int> occupied;
  for (int i = 0; i < field.occupancy.num_cells(); ++i)
    if (field.occupancy.Occupied(i)) occupied.push_back(i);
  b.stats_.cells_in = static_cast<int>(occupied.size());

  // Pre-pass: the density at the 8 octant centres of every occupied cell. A
  // cell goes on to the full bake if one of them, or the grid's own estimate,
  // reaches a fifth of sigma_min (the density of a NeRF falls off over a few
  // fine voxels around a surface, so a brick that passes the final test below
  // is not missed at this spacing).
  std::vector<int> cells;
  if (sigma_min <= 0.0f) {
    cells = occupied;
  } else {
    constexpr int kPre = 8;
    const int pre_per_task = 512;
    const int pre_tasks = (static_cast<int>(occupied.size()) + pre_per_task - 1) / pre_per_task;
    std::vector<uint8_t> keep(occupied.size(), 0);
    std::vector<std::vector<float>> xyz_buf(pool->num_threads()), sig_buf(pool->num_threads());
    std::vector<EvalBuffers> eval_buf(pool->num_threads());
    const float pre_thr = 0.2f * sigma_min;
    pool->ParallelFor(pre_tasks, [&](int task, int worker) {
      const int c0 = task * pre_per_task,
                c1 = std::min<int>(static_cast<int>(occupied.size()), c0 + pre_per_task);
      std::vector<float>& xyz = xyz_buf[worker];
      std::vector<float>& sig = sig_buf[worker];
      xyz.resize(3 * static_cast<size_t>(c1 - c0) * kPre);
      sig.resize(static_cast<size_t>(c1 - c0) * kPre);
      for (int k = c0; k < c1; ++k) {
        int x, y, z;
        field.occupancy.CellCoords(occupied[k], &x, &y, &z);
        for (int o = 0; o < kPre; ++o) {
          float* p = &xyz[3 * (static_cast<size_t>(k - c0) * kPre + o)];
          p[0] = (static_cast<float>(x) + ((o & 1) ? 0.75f : 0.25f)) / R;
          p[1] = (static_cast<float>(y) + ((o & 2) ? 0.75f : 0.25f)) / R;
          p[2] = (static_cast<float>(z) + ((o & 4) ? 0.75f : 0.25f)) / R;
        }
      }
      EvalDensity(model, xyz.data(), (c1 - c0) * kPre, sig.data(), &eval_buf[worker]);
      for (int k = c0; k < c1; ++k) {
        float mx = field.occupancy.density()[occupied[k]] > sigma_min ? pre_thr : 0.0f;
        for (int o = 0; o < kPre; ++o)
          mx = std::max(mx, sig[static_cast<size_t>(k - c0) * kPre + o]);
        keep[k] = mx >= pre_thr;
      }
    });
    for (size_t k = 0; k < occupied.size(); ++k)
      if (keep[k]) cells.push_back(occupied[k]);
  }
  b.stats_.cells_baked = static_cast<int>(cells.size());
  // The largest subdivision whose bricks fit into max_mb.
  int S = subdivision;
  auto brick_mb = [&](int s) {
    return static_cast<double>(cells.size()) * (s + 1) * (s + 1) * (s + 1) * sizeof(BakedVertex) /
           1048576.0;
  };
  while (S > 1 && brick_mb(S) > max_mb) --S;
  if (brick_mb(S) > max_mb)
    return ResourceExhaustedError(
        "bake: " + std::to_string(cells.size()) + " occupied cells need " +
        std::to_string(brick_mb(S)) + " MiB even at render.bake_subdivision 1, over " +
        "render.bake_max_mb " + std::to_string(max_mb) +
        " (raise it, raise render.occupancy_threshold or use render.mode exact)");
  b.S_ = S;
  b.V_ = S + 1;
  b.V3_ = b.V_ * b.V_ * b.V_;
  const int V = b.V_, V3 = b.V3_;
  b.stats_.subdivision = S;

  const int per_task = std::max(1, 4096 / V3);
  const int tasks = (static_cast<int>(cells.size()) + per_task - 1) / per_task;
  std::vector<TaskOut> outs(tasks);
  struct Buffers {
    std::vector<float> xyz, sigma, dir, cin, rgb;
    EvalBuffers eval;
  };
  std::vector<Buffers> bufs(pool->num_threads());
  pool->ParallelFor(tasks, [&](int task, int worker) {
    Buffers& bf = bufs[worker];
    const int c0 = task * per_task,
              c1 = std::min<int>(static_cast<int>(cells.size()), c0 + per_task);
    const int nc = c1 - c0;
    const int n = nc * V3;
    bf.xyz.resize(3 * static_cast<size_t>(n));
    for (int k = 0; k < nc; ++k) {
      int x, y, z;
      field.occupancy.CellCoords(cells[c0 + k], &x, &y, &z);
      float* p = bf.xyz.data() + 3 * static_cast<size_t>(k) * V3;
      for (int iz = 0; iz < V; ++iz)
        for (int iy = 0; iy < V; ++iy)
          for (int ix = 0; ix < V; ++ix) {
            p[0] = (static_cast<float>(x) + static_cast<float>(ix) / S) / R;
            p[1] = (static_cast<float>(y) + static_cast<float>(iy) / S) / R;
            p[2] = (static_cast<float>(z) + static_cast<float>(iz) / S) / R;
            p += 3;
          }
    }
    // Density network on every vertex (all outputs: the colour network needs them).
    EvalBuffers& ev = bf.eval;
    ev.Reserve(model, n);
    model.grid().Encode(bf.xyz.data(), n, ev.enc.data(), E);
    model.density_mlp().Forward(model.density_params(), ev.enc.data(), n, ev.dens_out.data(),
                                ev.scratch.data());
    bf.sigma.resize(n);
    for (int i = 0; i < n; ++i) bf.sigma[i] = model.Sigma(ev.dens_out[static_cast<size_t>(i) * D]);

    // Keep the bricks with some density; the view direction of each vertex
    // follows the gradient of the density logit (finite differences inside the brick).
    TaskOut& out = outs[task];
    std::vector<int> kept;
    for (int k = 0; k < nc; ++k) {
      float mx = 0.0f;
      for (int i = 0; i < V3; ++i) mx = std::max(mx, bf.sigma[static_cast<size_t>(k) * V3 + i]);
      if (mx > sigma_min) kept.push_back(k);
    }
    const int nk = static_cast<int>(kept.size());
    if (nk == 0) return;
    const int m = nk * V3;
    bf.cin.resize(static_cast<size_t>(C) * m);
    auto logit_at = [&](int k, int ix, int iy, int iz) {
      const float l = ev.dens_out[(static_cast<size_t>(k) * V3 + ix + V * (iy + V * iz)) * D];
      return l < logit_max ? l : logit_max;
    };
    for (int q = 0; q < nk; ++q) {
      const int k = kept[q];
      for (int iz = 0; iz < V; ++iz)
        for (int iy = 0; iy < V; ++iy)
          for (int ix = 0; ix < V; ++ix) {
            const int i = ix + V * (iy + V * iz);
            Eigen::Vector3f g;
            const int ix0 = std::max(ix - 1, 0), ix1 = std::min(ix + 1, V - 1);
            const int iy0 = std::max(iy - 1, 0), iy1 = std::min(iy + 1, V - 1);
            const int iz0 = std::max(iz - 1, 0), iz1 = std::min(iz + 1, V - 1);
            g.x() = V > 1 ? (logit_at(k, ix1, iy, iz) - logit_at(k, ix0, iy, iz)) /
                                static_cast<float>(ix1 - ix0)
                          : 0;
            g.y() = V > 1 ? (logit_at(k, ix, iy1, iz) - logit_at(k, ix, iy0, iz)) /
                                static_cast<float>(iy1 - iy0)
                          : 0;
            g.z() = V > 1 ? (logit_at(k, ix, iy, iz1) - logit_at(k, ix, iy, iz0)) /
                                static_cast<float>(iz1 - iz0)
                          : 0;
            Eigen::Vector3f d;
            if (ndc) {
              d = ndc_forward;
            } else {
              // aabb: model directions are map directions (isotropic scale).
              const float len = g.norm();
              d = len > 1e-6f ? Eigen::Vector3f(g / len) : Eigen::Vector3f(0.0f, 0.0f, -1.0f);
            }
            float* dst = bf.cin.data() + (static_cast<size_t>(q) * V3 + i) * C;
            const float* src = ev.dens_out.data() + (static_cast<size_t>(k) * V3 + i) * D;
            std::copy(src, src + D, dst);
            SphericalHarmonics16(d.x(), d.y(), d.z(), dst + D);
          }
    }
    ev.Reserve(model, m);
    bf.rgb.resize(3 * static_cast<size_t>(m));
    model.color_mlp().Forward(model.color_params(), bf.cin.data(), m, bf.rgb.data(),
                              ev.scratch.data());
    out.cells.reserve(nk);
    out.vertices.resize(static_cast<size_t>(m));
    for (int q = 0; q < nk; ++q) {
      const int k = kept[q];
      out.cells.push_back(cells[c0 + k]);
      for (int i = 0; i < V3; ++i) {
        BakedVertex& v = out.vertices[static_cast<size_t>(q) * V3 + i];
        v.sigma = bf.sigma[static_cast<size_t>(k) * V3 + i];
        for (int c = 0; c < 3; ++c) {
          const float logit = bf.rgb[3 * (static_cast<size_t>(q) * V3 + i) + c];
          const float col = 1.0f / (1.0f + std::exp(-logit));
          v.rgb[c] =
              static_cast<uint8_t>(std::lround(std::min(1.0f, std::max(0.0f, col)) * 255.0f));
        }
      }
    }
  });

  // Assemble the bricks in Morton (Z-order) order of their cells, so bricks
  // that are close in space are close in memory (a ray's next brick is then
  // often in cache). Deterministic whatever the thread count.
  struct Ref {
    uint64_t key;
    int task, q;
  };
  std::vector<Ref> refs;
  for (int task = 0; task < tasks; ++task)
    for (size_t q = 0; q < outs[task].cells.size(); ++q) {
      int x, y, z;
      field.occupancy.CellCoords(outs[task].cells[q], &x, &y, &z);
      uint64_t key = 0;
      for (int bit = 0; bit < 21; ++bit) {
        key |= (uint64_t((x >> bit) & 1) << (3 * bit)) |
               (uint64_t((y >> bit) & 1) << (3 * bit + 1)) |
               (uint64_t((z >> bit) & 1) << (3 * bit + 2));
      }
      refs.push_back({key, task, static_cast<int>(q)});
    }
  std::sort(refs.begin(), refs.end(), [](const Ref& a, const Ref& c) { return a.key < c.key; });
  b.brick_of_cell_.assign(static_cast<size_t>(R) * R * R, -1);
  b.vertices_.resize(refs.size() * V3);
  std::vector<uint64_t> bits((static_cast<size_t>(R) * R * R + 63) / 64, 0);
  int32_t next = 0;
  for (const Ref& r : refs) {
    const int cell = outs[r.task].cells[r.q];
    std::copy_n(outs[r.task].vertices.begin() + static_cast<size_t>(r.q) * V3, V3,
                b.vertices_.begin() + static_cast<size_t>(next) * V3);
    b.brick_of_cell_[cell] = next++;
    bits[cell >> 6] |= uint64_t{1} << (cell & 63);
  }
  outs.clear();
  b.occupancy_.SetBits(bits);
  b.stats_.bricks = next;
  b.stats_.bytes =
      b.vertices_.size() * sizeof(BakedVertex) + b.brick_of_cell_.size() * sizeof(int32_t);
  b.stats_.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return b;
}

}  // namespace nerfvins::nerf
