#include "plugins/renderer_mesh/rasterizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace nerfvins::mesh {

namespace {

constexpr int kTilePixels = Rasterizer::kTile * Rasterizer::kTile;
constexpr int kTrianglesPerTask = 256;
constexpr int32_t kNoTriangle = std::numeric_limits<int32_t>::max();

struct ClipVertex {
  Vec3 p;  // camera frame
  float u, v;
};

/// Sutherland-Hodgman against the plane z = near; keeps z >= near. Returns
/// the number of output vertices (0, 3 or 4).
int ClipNear(const ClipVertex in[3], double near, ClipVertex out[4]) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % 3];
    const bool a_in = a.p.z() >= near;
    const bool b_in = b.p.z() >= near;
    if (a_in) out[n++] = a;
    if (a_in != b_in) {
      const double t = (near - a.p.z()) / (b.p.z() - a.p.z());
      ClipVertex c;
      c.p = a.p + t * (b.p - a.p);
      c.p.z() = near;
      c.u = static_cast<float>(a.u + t * (b.u - a.u));
      c.v = static_cast<float>(a.v + t * (b.v - a.v));
      out[n++] = c;
    }
  }
  return n;
}

}  // namespace

float FastLog2(float x) {
  if (!(x > 1e-30f)) return -100.0f;
  uint32_t bits;
  std::memcpy(&bits, &x, sizeof(bits));
  const int e = static_cast<int>((bits >> 23) & 0xFF) - 127;
  bits = (bits & 0x007FFFFFu) | 0x3F800000u;
  float m;
  std::memcpy(&m, &bits, sizeof(m));  // m in [1, 2)
  // Least-squares fit of log2(1 + t) on [0, 1] by t (a1 + a2 t + ... + a5 t^4),
  // max error 2.9e-5.
  const float t = m - 1.0f;
  float p = t * 0.045878950f;
  p = t * (-0.194408323f + p);
  p = t * (0.415411186f + p);
  p = t * (-0.708678912f + p);
  p = t * (1.441825496f + p);
  return static_cast<float>(e) + p;
}

#if defined(__SSE2__)
namespace {
/// FastLog2 on 4 lanes; the same operations in the same order, so the lanes
/// equal the scalar function bit for bit.
inline __m128 FastLog2Sse(__m128 x) {
  const __m128i bits = _mm_castps_si128(x);
  const __m128 e = _mm_cvtepi32_ps(_mm_sub_epi32(
      _mm_and_si128(_mm_srli_epi32(bits, 23), _mm_set1_epi32(0xFF)), _mm_set1_epi32(127)));
  const __m128 m = _mm_castsi128_ps(
      _mm_or_si128(_mm_and_si128(bits, _mm_set1_epi32(0x007FFFFF)), _mm_set1_epi32(0x3F800000)));
  const __m128 t = _mm_sub_ps(m, _mm_set1_ps(1.0f));
  __m128 p = _mm_mul_ps(t, _mm_set1_ps(0.045878950f));
  p = _mm_mul_ps(t, _mm_add_ps(_mm_set1_ps(-0.194408323f), p));
  p = _mm_mul_ps(t, _mm_add_ps(_mm_set1_ps(0.415411186f), p));
  p = _mm_mul_ps(t, _mm_add_ps(_mm_set1_ps(-0.708678912f), p));
  p = _mm_mul_ps(t, _mm_add_ps(_mm_set1_ps(1.441825496f), p));
  const __m128 r = _mm_add_ps(e, p);
  const __m128 tiny = _mm_cmple_ps(x, _mm_set1_ps(1e-30f));  // false for NaN, hence "unord"
  const __m128 bad = _mm_or_ps(tiny, _mm_cmpunord_ps(x, x));
  return _mm_or_ps(_mm_and_ps(bad, _mm_set1_ps(-100.0f)), _mm_andnot_ps(bad, r));
}
}  // namespace
#endif

/// Per-camera cache: the ray of every pixel, laid out tile by tile.
struct Rasterizer::CameraRays {
  // Key.
  int width = 0, height = 0;
  DistortionModel model = DistortionModel::kNone;
  Vec8 params = Vec8::Zero();

  int tiles_x = 0, tiles_y = 0;
  // kTilePixels entries per tile; pixel (lx, ly) of tile t at t * 64 + ly * 8 + lx.
  std::vector<float> mx, my;              // normalized ray (NaN: no valid ray / outside)
  std::vector<float> j00, j01, j10, j11;  // d(x, y)/d(u, v)
  std::vector<float> box;                 // per tile: xmin, xmax, ymin, ymax (xmin > xmax: empty)
  std::vector<float> gbox;                // per tile, per group of 4 pixels (16): the same
  std::vector<float> col_min, col_max, row_min, row_max;
  // Monotone envelopes for range search: prefix max of col_max, suffix min
  // of col_min (same for rows). A column x can overlap [x0, x1] only if
  // col_prefix_max[x] >= x0 and col_suffix_min[x] <= x1.
  std::vector<float> col_prefix_max, col_suffix_min, row_prefix_max, row_suffix_min;
  float xmin = 0, xmax = -1, ymin = 0, ymax = -1;
  int invalid_pixels = 0;

  bool Matches(const Camera& c) const {
    return width == c.width() && height == c.height() && model == c.model() && params == c.params();
  }
};

struct Rasterizer::SetupTri {
  float c[9];  // c_0, c_1, c_2
  float n[3];  // c_0 + c_1 + c_2
  float D;     // P_0 . c_0 (> 0 after orientation)
  float inv_D;
  float au[3];               // sum_i u_i c_i: texture u = (au . d) / (n . d)
  float av[3];               // sum_i v_i c_i
  float bx0, bx1, by0, by1;  // bounding box in the normalized plane (slightly grown)
  float tex_w, tex_h;        // level-0 texture size (1 for flat colours)
  const Material* material;
  float shade;
  // Lights model only: the unit normal facing the camera, world and camera frame.
  float nw[3];
  float nc[3];
};

namespace {
/// A light of the lights model in the camera frame of one render.
struct CamLight {
  bool directional;
  float v[3];  // directional: direction to the light; point: position
  float color[3];
  float min_d2;
  const ShadowMap* shadow;
};
}  // namespace

namespace {
/// Indices [lo, hi] of the cells whose ranges may overlap [a, b], from the
/// monotone envelopes (empty when lo > hi).
void CellRange(const std::vector<float>& prefix_max, const std::vector<float>& suffix_min, double a,
               double b, int* lo, int* hi) {
  *lo = static_cast<int>(
      std::lower_bound(prefix_max.begin(), prefix_max.end(), static_cast<float>(a)) -
      prefix_max.begin());
  *hi = static_cast<int>(
            std::upper_bound(suffix_min.begin(), suffix_min.end(), static_cast<float>(b)) -
            suffix_min.begin()) -
        1;
}
}  // namespace

Rasterizer::Rasterizer() = default;
Rasterizer::~Rasterizer() = default;

const Rasterizer::CameraRays& Rasterizer::PrepareCamera(const Camera& camera, ThreadPool& pool) {
  for (size_t i = 0; i < rays_.size(); ++i) {
    if (rays_[i]->Matches(camera)) {
      std::rotate(rays_.begin(), rays_.begin() + i, rays_.begin() + i + 1);  // move to front
      stats_.camera_cached = true;
      return *rays_.front();
    }
  }
  stats_.camera_cached = false;
  auto r = std::make_unique<CameraRays>();
  r->width = camera.width();
  r->height = camera.height();
  r->model = camera.model();
  r->params = camera.params();
  r->tiles_x = (r->width + kTile - 1) / kTile;
  r->tiles_y = (r->height + kTile - 1) / kTile;
  const size_t ntiles = static_cast<size_t>(r->tiles_x) * r->tiles_y;
  const size_t n = ntiles * kTilePixels;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  r->mx.assign(n, nan);
  r->my.assign(n, nan);
  r->j00.assign(n, 0.0f);
  r->j01.assign(n, 0.0f);
  r->j10.assign(n, 0.0f);
  r->j11.assign(n, 0.0f);
  r->box.assign(ntiles * 4, 0.0f);
  r->gbox.assign(ntiles * kTilePixels, 0.0f);  // 16 groups x 4 values
  std::vector<int> invalid(ntiles, 0);

  pool.ParallelFor(static_cast<int>(ntiles), [&](int t, int) {
    const int tx = t % r->tiles_x, ty = t / r->tiles_x;
    float bx0 = std::numeric_limits<float>::infinity(), bx1 = -bx0, by0 = bx0, by1 = -bx0;
    for (int ly = 0; ly < kTile; ++ly) {
      for (int lx = 0; lx < kTile; ++lx) {
        const int u = tx * kTile + lx, v = ty * kTile + ly;
        if (u >= r->width || v >= r->height) continue;
        const size_t i = static_cast<size_t>(t) * kTilePixels + ly * kTile + lx;
        Vec2 m;
        Mat2 J;
        if (!camera.UndistortToNormalized(Vec2(u, v), &m)) {
          ++invalid[t];
          continue;
        }
        camera.DistortNormalized(m, &J);
        const double det = J.determinant();
        if (!(std::abs(det) > 1e-300) || !m.allFinite()) {
          ++invalid[t];
          continue;
        }
        const Mat2 Ji = J.inverse();  // d(x, y) / d(u, v)
        r->mx[i] = static_cast<float>(m.x());
        r->my[i] = static_cast<float>(m.y());
        r->j00[i] = static_cast<float>(Ji(0, 0));
        r->j01[i] = static_cast<float>(Ji(0, 1));
        r->j10[i] = static_cast<float>(Ji(1, 0));
        r->j11[i] = static_cast<float>(Ji(1, 1));
        bx0 = std::min(bx0, r->mx[i]);
        bx1 = std::max(bx1, r->mx[i]);
        by0 = std::min(by0, r->my[i]);
        by1 = std::max(by1, r->my[i]);
      }
    }
    float* b = &r->box[static_cast<size_t>(t) * 4];
    b[0] = bx0, b[1] = bx1, b[2] = by0, b[3] = by1;  // bx0 > bx1 when empty
    for (int g = 0; g < kTilePixels / 4; ++g) {
      float* gb = &r->gbox[static_cast<size_t>(t) * kTilePixels + 4 * g];
      gb[0] = gb[2] = std::numeric_limits<float>::infinity();
      gb[1] = gb[3] = -std::numeric_limits<float>::infinity();
      for (int k = 0; k < 4; ++k) {
        const size_t i = static_cast<size_t>(t) * kTilePixels + 4 * g + k;
        if (std::isnan(r->mx[i])) continue;
        gb[0] = std::min(gb[0], r->mx[i]);
        gb[1] = std::max(gb[1], r->mx[i]);
        gb[2] = std::min(gb[2], r->my[i]);
        gb[3] = std::max(gb[3], r->my[i]);
      }
    }
  });

  const float inf = std::numeric_limits<float>::infinity();
  r->col_min.assign(r->tiles_x, inf);
  r->col_max.assign(r->tiles_x, -inf);
  r->row_min.assign(r->tiles_y, inf);
  r->row_max.assign(r->tiles_y, -inf);
  r->xmin = r->ymin = inf;
  r->xmax = r->ymax = -inf;
  for (size_t t = 0; t < ntiles; ++t) {
    r->invalid_pixels += invalid[t];
    const float* b = &r->box[t * 4];
    if (b[0] > b[1]) continue;
    const int tx = static_cast<int>(t) % r->tiles_x, ty = static_cast<int>(t) / r->tiles_x;
    r->col_min[tx] = std::min(r->col_min[tx], b[0]);
    r->col_max[tx] = std::max(r->col_max[tx], b[1]);
    r->row_min[ty] = std::min(r->row_min[ty], b[2]);
    r->row_max[ty] = std::max(r->row_max[ty], b[3]);
    r->xmin = std::min(r->xmin, b[0]);
    r->xmax = std::max(r->xmax, b[1]);
    r->ymin = std::min(r->ymin, b[2]);
    r->ymax = std::max(r->ymax, b[3]);
  }
  auto envelopes = [](const std::vector<float>& mn, const std::vector<float>& mx,
                      std::vector<float>* prefix_max, std::vector<float>* suffix_min) {
    const size_t n = mn.size();
    prefix_max->resize(n);
    suffix_min->resize(n);
    float m = -std::numeric_limits<float>::infinity();
    for (size_t i = 0; i < n; ++i) (*prefix_max)[i] = m = std::max(m, mx[i]);
    m = std::numeric_limits<float>::infinity();
    for (size_t i = n; i-- > 0;) (*suffix_min)[i] = m = std::min(m, mn[i]);
  };
  envelopes(r->col_min, r->col_max, &r->col_prefix_max, &r->col_suffix_min);
  envelopes(r->row_min, r->row_max, &r->row_prefix_max, &r->row_suffix_min);
  if (rays_.size() >= kCameraCacheSize) rays_.pop_back();
  rays_.insert(rays_.begin(), std::move(r));
  return *rays_.front();
}

Status Rasterizer::Render(const Scene& scene, const SE3d& T_world_cam, const Camera& camera,
                          const RenderSettings& settings, ThreadPool& pool, RenderBuffers* out) {
  if (camera.width() < 1 || camera.height() < 1)
    return InvalidArgumentError("camera has an empty image size");
  if (!(settings.near_m > 0.0)) return InvalidArgumentError("near_m must be > 0");
  using Clock = std::chrono::steady_clock;
  auto ms_since = [](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  };
  const Clock::time_point t_camera = Clock::now();
  const CameraRays& R = PrepareCamera(camera, pool);
  stats_.camera_ms = ms_since(t_camera);
  const Clock::time_point t_setup = Clock::now();
  const int nthreads = pool.num_threads();
  const int ntiles = R.tiles_x * R.tiles_y;
  const int ntris = static_cast<int>(scene.triangles.size());
  if (static_cast<int64_t>(ntris) * 2 >= kNoTriangle)
    return ResourceExhaustedError("scene has too many triangles (" + std::to_string(ntris) + ")");

  // 1. Vertices to the camera frame.
  const SE3d T_cam_world = T_world_cam.inverse();
  const Mat3 R_cw = T_cam_world.R();
  const Vec3 p_cw = T_cam_world.p();
  cam_vertices_.resize(scene.vertices.size());
  const int nverts = static_cast<int>(scene.vertices.size());
  const int vchunks = (nverts + 4095) / 4096;
  pool.ParallelFor(vchunks, [&](int c, int) {
    const int end = std::min(nverts, (c + 1) * 4096);
    for (int i = c * 4096; i < end; ++i) cam_vertices_[i] = R_cw * scene.vertices[i] + p_cw;
  });

  // Lights model: the lights in the camera frame.
  const bool lit = scene.shading == ShadingModel::kLights;
  std::vector<CamLight> cam_lights;
  const Vec3 cam_centre = T_world_cam.p();
  const Mat3 R_wc = T_world_cam.R();
  if (lit) {
    for (size_t i = 0; i < scene.lights.size(); ++i) {
      const Light& L = scene.lights[i];
      CamLight c{};
      c.directional = L.type == Light::Type::kDirectional;
      const Vec3 v =
          c.directional ? Vec3(R_cw * L.direction_to_light) : Vec3(R_cw * L.position + p_cw);
      for (int a = 0; a < 3; ++a) c.v[a] = static_cast<float>(v[a]);
      for (int a = 0; a < 3; ++a) c.color[a] = L.color_rgb[a];
      c.min_d2 = static_cast<float>(L.min_distance_m * L.min_distance_m);
      c.shadow = i < scene.shadow_maps.size() ? scene.shadow_maps[i].get() : nullptr;
      cam_lights.push_back(c);
    }
  }

  // 2. Setup, near clipping, culling and binning (per-thread bins).
  setup_.resize(static_cast<size_t>(ntris) * 2);
  if (static_cast<int>(bins_.size()) != nthreads) bins_.assign(nthreads, {});
  for (auto& per_thread : bins_) {
    if (static_cast<int>(per_thread.size()) != ntiles) per_thread.assign(ntiles, {});
    for (auto& b : per_thread) b.clear();
  }
  setup_count_.assign(nthreads, 0);
  const double near = settings.near_m;
  const bool have_rays = R.xmin <= R.xmax;
  const int tchunks = have_rays ? (ntris + kTrianglesPerTask - 1) / kTrianglesPerTask : 0;

  pool.ParallelFor(tchunks, [&](int chunk, int thread) {
    auto& bins = bins_[thread];
    const int end = std::min(ntris, (chunk + 1) * kTrianglesPerTask);
    for (int t = chunk * kTrianglesPerTask; t < end; ++t) {
      const Scene::Triangle& tri = scene.triangles[t];
      ClipVertex in[3];
      int n_in_front = 0;
      for (int k = 0; k < 3; ++k) {
        in[k].p = cam_vertices_[tri.v[k]];
        in[k].u = tri.uv[2 * k];
        in[k].v = tri.uv[2 * k + 1];
        n_in_front += in[k].p.z() >= near;
      }
      if (n_in_front == 0) continue;
      ClipVertex poly[4];
      int npoly = 3;
      if (n_in_front == 3) {
        std::copy(in, in + 3, poly);
      } else {
        npoly = ClipNear(in, near, poly);
        if (npoly < 3) continue;
      }
      for (int sub = 0; sub + 2 < npoly; ++sub) {
        const ClipVertex* V[3] = {&poly[0], &poly[sub + 1], &poly[sub + 2]};
        const Vec3& P0 = V[0]->p;
        const Vec3& P1 = V[1]->p;
        const Vec3& P2 = V[2]->p;
        Vec3 c0 = P1.cross(P2), c1 = P2.cross(P0), c2 = P0.cross(P1);
        double D = P0.dot(c0);
        const double scale = P0.norm() * P1.norm() * P2.norm();
        if (!(std::abs(D) > 1e-12 * scale)) continue;  // edge-on (zero projected area)
        if (D < 0) {
          c0 = -c0, c1 = -c1, c2 = -c2, D = -D;
        }
        const Vec3 nn = c0 + c1 + c2;
        // Bounding box in the normalized plane.
        double bx0 = std::numeric_limits<double>::infinity(), bx1 = -bx0, by0 = bx0, by1 = -bx0;
        for (int k = 0; k < 3; ++k) {
          const double x = V[k]->p.x() / V[k]->p.z(), y = V[k]->p.y() / V[k]->p.z();
          bx0 = std::min(bx0, x), bx1 = std::max(bx1, x);
          by0 = std::min(by0, y), by1 = std::max(by1, y);
        }
        if (bx1 < R.xmin || bx0 > R.xmax || by1 < R.ymin || by0 > R.ymax) continue;

        const uint32_t slot = static_cast<uint32_t>(2 * t + sub);
        SetupTri& s = setup_[slot];
        const Vec3* cs[3] = {&c0, &c1, &c2};
        for (int k = 0; k < 3; ++k)
          for (int a = 0; a < 3; ++a) s.c[3 * k + a] = static_cast<float>((*cs[k])[a]);
        for (int a = 0; a < 3; ++a) s.n[a] = static_cast<float>(nn[a]);
        s.D = static_cast<float>(D);
        s.inv_D = static_cast<float>(1.0 / D);
        for (int a = 0; a < 3; ++a) {
          s.au[a] = static_cast<float>(V[0]->u * c0[a] + V[1]->u * c1[a] + V[2]->u * c2[a]);
          s.av[a] = static_cast<float>(V[0]->v * c0[a] + V[1]->v * c1[a] + V[2]->v * c2[a]);
        }
        const double grow =
            1e-6 * (1.0 + std::max({std::abs(bx0), std::abs(bx1), std::abs(by0), std::abs(by1)}));
        s.bx0 = static_cast<float>(bx0 - grow);
        s.bx1 = static_cast<float>(bx1 + grow);
        s.by0 = static_cast<float>(by0 - grow);
        s.by1 = static_cast<float>(by1 + grow);
        s.material = &scene.materials[tri.material];
        s.tex_w = s.material->texture ? static_cast<float>(s.material->texture->width()) : 1.0f;
        s.tex_h = s.material->texture ? static_cast<float>(s.material->texture->height()) : 1.0f;
        s.shade = tri.shade;
        if (lit) {
          Vec3 nw(tri.normal[0], tri.normal[1], tri.normal[2]);
          if (nw.dot(cam_centre - scene.vertices[tri.v[0]]) < 0.0) nw = -nw;
          const Vec3 nc = R_cw * nw;
          for (int a = 0; a < 3; ++a) {
            s.nw[a] = static_cast<float>(nw[a]);
            s.nc[a] = static_cast<float>(nc[a]);
          }
        }
        ++setup_count_[thread];

        // Candidate tile columns / rows, then the exact tile tests.
        int tx0, tx1, ty0, ty1;
        CellRange(R.col_prefix_max, R.col_suffix_min, bx0, bx1, &tx0, &tx1);
        CellRange(R.row_prefix_max, R.row_suffix_min, by0, by1, &ty0, &ty1);
        for (int ty = ty0; ty <= ty1; ++ty) {
          for (int tx = tx0; tx <= tx1; ++tx) {
            const int tile = ty * R.tiles_x + tx;
            const float* b = &R.box[static_cast<size_t>(tile) * 4];
            if (b[0] > b[1] || b[1] < bx0 || b[0] > bx1 || b[3] < by0 || b[2] > by1) continue;
            bool outside = false;
            for (int k = 0; k < 3 && !outside; ++k) {
              const Vec3& c = *cs[k];
              const double emax = c.z() + std::max(c.x() * b[0], c.x() * b[1]) +
                                  std::max(c.y() * b[2], c.y() * b[3]);
              const double tol = 1e-6 * (std::abs(c.x()) + std::abs(c.y()) + std::abs(c.z()));
              outside = emax < -tol;
            }
            if (!outside) bins[tile].push_back(slot);
          }
        }
      }
    }
  });

  stats_.setup_ms = ms_since(t_setup);

  // 3. Per tile: z-buffer pass, then deferred shading.
  const Clock::time_point t_raster = Clock::now();
  out->width = camera.width();
  out->height = camera.height();
  out->rgb.resize(static_cast<size_t>(out->width) * out->height * 3);
  out->depth.resize(static_cast<size_t>(out->width) * out->height);
  const float bias = settings.lod_bias;
  const TextureFilter filter = settings.filter;
  const SrgbTables& srgb = GetSrgbTables();
  std::vector<int64_t> entries(nthreads, 0);

  pool.ParallelFor(ntiles, [&](int tile, int thread) {
    alignas(16) float zb[kTilePixels];
    alignas(16) int32_t id[kTilePixels];
    for (int p = 0; p < kTilePixels; ++p) {
      zb[p] = 0.0f;
      id[p] = kNoTriangle;
    }
    const float* mx = &R.mx[static_cast<size_t>(tile) * kTilePixels];
    const float* my = &R.my[static_cast<size_t>(tile) * kTilePixels];
    const float* gbox = &R.gbox[static_cast<size_t>(tile) * kTilePixels];
    for (int th = 0; th < nthreads; ++th) {
      const std::vector<uint32_t>& list = bins_[th][tile];
      entries[thread] += static_cast<int64_t>(list.size());
      for (const uint32_t slot_u : list) {
        const int32_t slot = static_cast<int32_t>(slot_u);
        const SetupTri& s = setup_[slot];
        const float n0 = s.n[0] * s.inv_D, n1 = s.n[1] * s.inv_D, n2 = s.n[2] * s.inv_D;
#if defined(__SSE2__)
        // 4 pixels at a time: inside = all e_i >= 0; closer = w > zb, ties by slot.
        const __m128 c00 = _mm_set1_ps(s.c[0]), c01 = _mm_set1_ps(s.c[1]),
                     c02 = _mm_set1_ps(s.c[2]);
        const __m128 c10 = _mm_set1_ps(s.c[3]), c11 = _mm_set1_ps(s.c[4]),
                     c12 = _mm_set1_ps(s.c[5]);
        const __m128 c20 = _mm_set1_ps(s.c[6]), c21 = _mm_set1_ps(s.c[7]),
                     c22 = _mm_set1_ps(s.c[8]);
        const __m128 w0 = _mm_set1_ps(n0), w1 = _mm_set1_ps(n1), w2 = _mm_set1_ps(n2);
        const __m128 zero = _mm_setzero_ps();
        const __m128i slotv = _mm_set1_epi32(slot);
        for (int p = 0; p < kTilePixels; p += 4) {
          const float* gb = gbox + p;  // group p / 4
          if (gb[1] < s.bx0 || gb[0] > s.bx1 || gb[3] < s.by0 || gb[2] > s.by1) continue;
          const __m128 x = _mm_load_ps(mx + p), y = _mm_load_ps(my + p);
          const __m128 e0 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(c00, x), _mm_mul_ps(c01, y)), c02);
          const __m128 e1 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(c10, x), _mm_mul_ps(c11, y)), c12);
          const __m128 e2 = _mm_add_ps(_mm_add_ps(_mm_mul_ps(c20, x), _mm_mul_ps(c21, y)), c22);
          const __m128 inside = _mm_and_ps(
              _mm_and_ps(_mm_cmpge_ps(e0, zero), _mm_cmpge_ps(e1, zero)), _mm_cmpge_ps(e2, zero));
          if (_mm_movemask_ps(inside) == 0) continue;
          const __m128 w = _mm_add_ps(_mm_add_ps(_mm_mul_ps(w0, x), _mm_mul_ps(w1, y)), w2);
          const __m128 z = _mm_load_ps(zb + p);
          const __m128i ids = _mm_load_si128(reinterpret_cast<const __m128i*>(id + p));
          const __m128 tie =
              _mm_and_ps(_mm_cmpeq_ps(w, z), _mm_castsi128_ps(_mm_cmplt_epi32(slotv, ids)));
          const __m128 hit = _mm_and_ps(inside, _mm_or_ps(_mm_cmpgt_ps(w, z), tie));
          _mm_store_ps(zb + p, _mm_or_ps(_mm_and_ps(hit, w), _mm_andnot_ps(hit, z)));
          const __m128i hi = _mm_castps_si128(hit);
          _mm_store_si128(reinterpret_cast<__m128i*>(id + p),
                          _mm_or_si128(_mm_and_si128(hi, slotv), _mm_andnot_si128(hi, ids)));
        }
#else
        for (int p = 0; p < kTilePixels; ++p) {
          const float x = mx[p], y = my[p];
          const float e0 = s.c[0] * x + s.c[1] * y + s.c[2];
          const float e1 = s.c[3] * x + s.c[4] * y + s.c[5];
          const float e2 = s.c[6] * x + s.c[7] * y + s.c[8];
          const float w = n0 * x + n1 * y + n2;  // 1 / z
          const bool closer = (w > zb[p]) | ((w == zb[p]) & (slot < id[p]));
          const bool hit = (e0 >= 0.0f) & (e1 >= 0.0f) & (e2 >= 0.0f) & closer;
          zb[p] = hit ? w : zb[p];
          id[p] = hit ? slot : id[p];
        }
#endif
      }
    }

    const int tx = tile % R.tiles_x, ty = tile / R.tiles_x;
    const size_t base = static_cast<size_t>(tile) * kTilePixels;
    const bool trilinear = filter == TextureFilter::kTrilinear;
    // Deferred shading, 4 pixels (half a tile row) at a time: the geometry
    // (depth, texture coordinates, mip level) in SSE, then the texel taps.
    for (int p0 = 0; p0 < kTilePixels; p0 += 4) {
      const int v = ty * kTile + p0 / kTile;
      if (v >= out->height) break;
      const int u0 = tx * kTile + p0 % kTile;
      if (u0 >= out->width) continue;
      int any = kNoTriangle;
      bool same = true;
      for (int k = 0; k < 4; ++k) {
        if (id[p0 + k] != kNoTriangle && any == kNoTriangle) any = id[p0 + k];
        same = same && id[p0 + k] == id[p0];
      }
      alignas(16) float depth4[4], tu4[4], tv4[4], lod4[4];
      if (any != kNoTriangle) {
        // Per-lane triangle constants (lanes without a triangle borrow one).
        alignas(16) float cn0[4], cn1[4], cn2[4], cD[4], cu0[4], cu1[4], cu2[4], cv0[4], cv1[4],
            cv2[4], cW[4], cH[4];
        auto gather = [&] {
          for (int k = 0; k < 4; ++k) {
            const SetupTri& t = setup_[id[p0 + k] != kNoTriangle ? id[p0 + k] : any];
            cn0[k] = t.n[0], cn1[k] = t.n[1], cn2[k] = t.n[2], cD[k] = t.D;
            cu0[k] = t.au[0], cu1[k] = t.au[1], cu2[k] = t.au[2];
            cv0[k] = t.av[0], cv1[k] = t.av[1], cv2[k] = t.av[2];
            cW[k] = t.tex_w, cH[k] = t.tex_h;
          }
        };
#if defined(__SSE2__)
        __m128 n0, n1, n2, Dv, a0, a1, a2, b0, b1, b2, W, H;
        if (same) {  // the common case: broadcast one triangle's constants
          const SetupTri& t = setup_[any];
          n0 = _mm_set1_ps(t.n[0]), n1 = _mm_set1_ps(t.n[1]), n2 = _mm_set1_ps(t.n[2]);
          Dv = _mm_set1_ps(t.D);
          a0 = _mm_set1_ps(t.au[0]), a1 = _mm_set1_ps(t.au[1]), a2 = _mm_set1_ps(t.au[2]);
          b0 = _mm_set1_ps(t.av[0]), b1 = _mm_set1_ps(t.av[1]), b2 = _mm_set1_ps(t.av[2]);
          W = _mm_set1_ps(t.tex_w), H = _mm_set1_ps(t.tex_h);
        } else {
          gather();
          n0 = _mm_load_ps(cn0), n1 = _mm_load_ps(cn1), n2 = _mm_load_ps(cn2), Dv = _mm_load_ps(cD);
          a0 = _mm_load_ps(cu0), a1 = _mm_load_ps(cu1), a2 = _mm_load_ps(cu2);
          b0 = _mm_load_ps(cv0), b1 = _mm_load_ps(cv1), b2 = _mm_load_ps(cv2);
          W = _mm_load_ps(cW), H = _mm_load_ps(cH);
        }
        const __m128 x = _mm_load_ps(mx + p0), y = _mm_load_ps(my + p0);
        const __m128 S = _mm_add_ps(_mm_add_ps(_mm_mul_ps(n0, x), _mm_mul_ps(n1, y)), n2);
        const __m128 inv_S = _mm_div_ps(_mm_set1_ps(1.0f), S);
        _mm_store_ps(depth4, _mm_mul_ps(Dv, inv_S));
        const __m128 tu =
            _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(a0, x), _mm_mul_ps(a1, y)), a2), inv_S);
        const __m128 tv =
            _mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(b0, x), _mm_mul_ps(b1, y)), b2), inv_S);
        _mm_store_ps(tu4, tu);
        _mm_store_ps(tv4, tv);
        if (trilinear) {
          // d(tu, tv)/d(x, y), then along the pixel axes through d(x, y)/d(u, v).
          const __m128 du_dx = _mm_mul_ps(_mm_sub_ps(a0, _mm_mul_ps(tu, n0)), inv_S);
          const __m128 du_dy = _mm_mul_ps(_mm_sub_ps(a1, _mm_mul_ps(tu, n1)), inv_S);
          const __m128 dv_dx = _mm_mul_ps(_mm_sub_ps(b0, _mm_mul_ps(tv, n0)), inv_S);
          const __m128 dv_dy = _mm_mul_ps(_mm_sub_ps(b1, _mm_mul_ps(tv, n1)), inv_S);
          const __m128 j00 = _mm_load_ps(&R.j00[base + p0]), j01 = _mm_load_ps(&R.j01[base + p0]);
          const __m128 j10 = _mm_load_ps(&R.j10[base + p0]), j11 = _mm_load_ps(&R.j11[base + p0]);
          const __m128 au =
              _mm_mul_ps(_mm_add_ps(_mm_mul_ps(du_dx, j00), _mm_mul_ps(du_dy, j10)), W);
          const __m128 av =
              _mm_mul_ps(_mm_add_ps(_mm_mul_ps(dv_dx, j00), _mm_mul_ps(dv_dy, j10)), H);
          const __m128 bu =
              _mm_mul_ps(_mm_add_ps(_mm_mul_ps(du_dx, j01), _mm_mul_ps(du_dy, j11)), W);
          const __m128 bv =
              _mm_mul_ps(_mm_add_ps(_mm_mul_ps(dv_dx, j01), _mm_mul_ps(dv_dy, j11)), H);
          const __m128 rho2 = _mm_max_ps(_mm_add_ps(_mm_mul_ps(au, au), _mm_mul_ps(av, av)),
                                         _mm_add_ps(_mm_mul_ps(bu, bu), _mm_mul_ps(bv, bv)));
          _mm_store_ps(lod4, _mm_add_ps(_mm_mul_ps(_mm_set1_ps(0.5f), FastLog2Sse(rho2)),
                                        _mm_set1_ps(bias)));
        }
#else
        gather();
        for (int k = 0; k < 4; ++k) {
          const float x = mx[p0 + k], y = my[p0 + k];
          const float S = cn0[k] * x + cn1[k] * y + cn2[k];
          const float inv_S = 1.0f / S;
          depth4[k] = cD[k] * inv_S;
          const float tu = (cu0[k] * x + cu1[k] * y + cu2[k]) * inv_S;
          const float tv = (cv0[k] * x + cv1[k] * y + cv2[k]) * inv_S;
          tu4[k] = tu, tv4[k] = tv;
          if (trilinear) {
            const float du_dx = (cu0[k] - tu * cn0[k]) * inv_S, du_dy = (cu1[k] - tu * cn1[k]) * inv_S;
            const float dv_dx = (cv0[k] - tv * cn0[k]) * inv_S, dv_dy = (cv1[k] - tv * cn1[k]) * inv_S;
            const size_t i = base + p0 + k;
            const float au = (du_dx * R.j00[i] + du_dy * R.j10[i]) * cW[k];
            const float av = (dv_dx * R.j00[i] + dv_dy * R.j10[i]) * cH[k];
            const float bu = (du_dx * R.j01[i] + du_dy * R.j11[i]) * cW[k];
            const float bv = (dv_dx * R.j01[i] + dv_dy * R.j11[i]) * cH[k];
            lod4[k] = 0.5f * FastLog2(std::max(au * au + av * av, bu * bu + bv * bv)) + bias;
          }
        }
#endif
      }
      for (int k = 0; k < 4; ++k) {
        const int u = u0 + k;
        if (u >= out->width) break;
        const int p = p0 + k;
        const size_t o = static_cast<size_t>(v) * out->width + u;
        uint8_t* px = &out->rgb[3 * o];
        if (id[p] == kNoTriangle) {
          px[0] = scene.background_rgb[0];
          px[1] = scene.background_rgb[1];
          px[2] = scene.background_rgb[2];
          out->depth[o] = 0.0f;
          continue;
        }
        const SetupTri& s = setup_[id[p]];
        out->depth[o] = depth4[k];
        const Material& mat = *s.material;
        alignas(16) float rgba[4];
        if (mat.texture) {
          mat.texture->SampleRgba(tu4[k], tv4[k], trilinear ? lod4[k] : 0.0f, mat.wrap, filter,
                                  rgba);
        } else {
          rgba[0] = mat.color_rgb[0], rgba[1] = mat.color_rgb[1], rgba[2] = mat.color_rgb[2];
          rgba[3] = 0.0f;
        }
        if (lit) {
          // Lights model (lighting.h): per-pixel irradiance in linear light.
          const float z = depth4[k];
          const float pc[3] = {z * mx[p], z * my[p], z};
          float pw[3];
          for (int r = 0; r < 3; ++r)
            pw[r] = static_cast<float>(R_wc(r, 0) * pc[0] + R_wc(r, 1) * pc[1] +
                                       R_wc(r, 2) * pc[2] + cam_centre[r]);
          float E[3] = {scene.ambient_rgb[0], scene.ambient_rgb[1], scene.ambient_rgb[2]};
          for (const CamLight& L : cam_lights) {
            float l[3], att = 1.0f;
            if (L.directional) {
              l[0] = L.v[0], l[1] = L.v[1], l[2] = L.v[2];
            } else {
              const float d[3] = {L.v[0] - pc[0], L.v[1] - pc[1], L.v[2] - pc[2]};
              const float d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
              const float inv = 1.0f / std::sqrt(std::max(d2, 1e-12f));
              l[0] = d[0] * inv, l[1] = d[1] * inv, l[2] = d[2] * inv;
              att = 1.0f / std::max(d2, L.min_d2);
            }
            const float ndl = s.nc[0] * l[0] + s.nc[1] * l[1] + s.nc[2] * l[2];
            if (!(ndl > 0.0f)) continue;
            const float vis = L.shadow ? L.shadow->Visibility(pw, s.nw) : 1.0f;
            const float f = ndl * att * vis;
            E[0] += L.color[0] * f, E[1] += L.color[1] * f, E[2] += L.color[2] * f;
          }
          for (int c = 0; c < 3; ++c) px[c] = srgb.Encode(srgb.Decode(rgba[c]) * E[c]);
          continue;
        }
#if defined(__SSE2__)
        // Scale, round to nearest, saturate to [0, 255], write 3 bytes.
        __m128i q = _mm_cvtps_epi32(_mm_mul_ps(_mm_load_ps(rgba), _mm_set1_ps(s.shade)));
        q = _mm_packs_epi32(q, q);
        q = _mm_packus_epi16(q, q);
        const uint32_t packed = static_cast<uint32_t>(_mm_cvtsi128_si32(q));
        px[0] = static_cast<uint8_t>(packed);
        px[1] = static_cast<uint8_t>(packed >> 8);
        px[2] = static_cast<uint8_t>(packed >> 16);
#else
        for (int c = 0; c < 3; ++c) {
          const float val = std::nearbyint(rgba[c] * s.shade);
          px[c] = static_cast<uint8_t>(val >= 255.0f ? 255.0f : (val <= 0.0f ? 0.0f : val));
        }
#endif
      }
    }
  });

  stats_.raster_ms = ms_since(t_raster);
  stats_.triangles = ntris;
  stats_.setup_triangles = 0;
  for (int c : setup_count_) stats_.setup_triangles += c;
  stats_.bin_entries = 0;
  for (int64_t e : entries) stats_.bin_entries += e;
  stats_.invalid_pixels = R.invalid_pixels;
  return Status::Ok();
}

}  // namespace nerfvins::mesh
