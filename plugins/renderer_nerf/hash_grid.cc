#include "plugins/renderer_nerf/hash_grid.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "plugins/renderer_nerf/simd_kernels.h"

namespace nerfvins::nerf {

namespace {

constexpr uint32_t kPrime1 = 2654435761u;
constexpr uint32_t kPrime2 = 805459861u;

// The 8 vertices of the cell around a point at one level, and their
// trilinear weights. Corner c has offsets (c & 1, (c >> 1) & 1, (c >> 2) & 1).
struct Cell {
  uint32_t row[8];
  float w[8];
  float frac[3];
};

inline void CellCorners(const HashGridLevel& lv, uint32_t mask, const float* x, Cell* cell) {
  const float n = static_cast<float>(lv.resolution);
  uint32_t v0[3];
  for (int a = 0; a < 3; ++a) {
    // Clamp into [0, N]; the comparisons also map NaN to 0, so a bad input
    // cannot index out of range.
    float p = x[a] * n;
    p = p > 0.0f ? p : 0.0f;
    p = p < n ? p : n;
    const float fl = std::floor(p);
    uint32_t i = static_cast<uint32_t>(fl);
    if (i >= static_cast<uint32_t>(lv.resolution)) i = lv.resolution - 1;
    v0[a] = i;
    cell->frac[a] = p - static_cast<float>(i);
  }
  uint32_t hx[2], hy[2], hz[2];
  if (lv.dense) {
    const uint32_t stride_y = lv.resolution + 1;
    const uint32_t stride_z = stride_y * stride_y;
    hx[0] = v0[0];
    hx[1] = v0[0] + 1;
    hy[0] = v0[1] * stride_y;
    hy[1] = hy[0] + stride_y;
    hz[0] = v0[2] * stride_z;
    hz[1] = hz[0] + stride_z;
    for (int c = 0; c < 8; ++c) cell->row[c] = hx[c & 1] + hy[(c >> 1) & 1] + hz[(c >> 2) & 1];
  } else {
    hx[0] = v0[0];
    hx[1] = v0[0] + 1;
    hy[0] = v0[1] * kPrime1;
    hy[1] = (v0[1] + 1) * kPrime1;
    hz[0] = v0[2] * kPrime2;
    hz[1] = (v0[2] + 1) * kPrime2;
    for (int c = 0; c < 8; ++c)
      cell->row[c] = (hx[c & 1] ^ hy[(c >> 1) & 1] ^ hz[(c >> 2) & 1]) & mask;
  }
  const float fx = cell->frac[0], fy = cell->frac[1], fz = cell->frac[2];
  const float wx[2] = {1.0f - fx, fx}, wy[2] = {1.0f - fy, fy}, wz[2] = {1.0f - fz, fz};
  for (int c = 0; c < 8; ++c) cell->w[c] = wx[c & 1] * wy[(c >> 1) & 1] * wz[(c >> 2) & 1];
}

template <int F>
void EncodeLevelT(const HashGridLevel& lv, uint32_t mask, const float* table, const float* xyz,
                  int n, float* out, int out_stride) {
  Cell cell;
  for (int i = 0; i < n; ++i) {
    CellCorners(lv, mask, xyz + 3 * i, &cell);
    float acc[F] = {};
    for (int c = 0; c < 8; ++c) {
      const float* e = table + static_cast<size_t>(cell.row[c]) * F;
      for (int f = 0; f < F; ++f) acc[f] += cell.w[c] * e[f];
    }
    float* o = out + static_cast<size_t>(i) * out_stride;
    for (int f = 0; f < F; ++f) o[f] = acc[f];
  }
}

template <int F>
void BackwardLevelT(const HashGridLevel& lv, uint32_t mask, const float* xyz, const float* d_out,
                    int n, int d_stride, float* grad, uint8_t* flag,
                    std::vector<uint32_t>* touched) {
  Cell cell;
  for (int i = 0; i < n; ++i) {
    const float* g = d_out + static_cast<size_t>(i) * d_stride;
    bool any = false;
    for (int f = 0; f < F; ++f) any |= (g[f] != 0.0f);
    if (!any) continue;
    CellCorners(lv, mask, xyz + 3 * i, &cell);
    for (int c = 0; c < 8; ++c) {
      const uint32_t row = cell.row[c];
      float* e = grad + static_cast<size_t>(row) * F;
      for (int f = 0; f < F; ++f) e[f] += cell.w[c] * g[f];
      if (!flag[row]) {
        flag[row] = 1;
        touched->push_back(row);
      }
    }
  }
}

}  // namespace

Result<HashGrid> HashGrid::Create(const HashGridOptions& o) {
  if (o.levels < 1 || o.levels > 32)
    return InvalidArgumentError("model.grid.levels must be in [1, 32], got " +
                                std::to_string(o.levels));
  if (o.features_per_level != 1 && o.features_per_level != 2 && o.features_per_level != 4 &&
      o.features_per_level != 8)
    return InvalidArgumentError("model.grid.features_per_level must be 1, 2, 4 or 8, got " +
                                std::to_string(o.features_per_level));
  if (o.log2_table_size < 10 || o.log2_table_size > 24)
    return InvalidArgumentError("model.grid.log2_table_size must be in [10, 24], got " +
                                std::to_string(o.log2_table_size));
  if (o.base_resolution < 2 || o.max_resolution < o.base_resolution || o.max_resolution > 65536)
    return InvalidArgumentError(
        "model.grid: need 2 <= base_resolution <= max_resolution <= 65536, got " +
        std::to_string(o.base_resolution) + " and " + std::to_string(o.max_resolution));
  HashGrid g;
  g.options_ = o;
  g.growth_ = o.levels > 1 ? std::exp((std::log(static_cast<double>(o.max_resolution)) -
                                       std::log(static_cast<double>(o.base_resolution))) /
                                      (o.levels - 1))
                           : 1.0;
  const uint64_t table = uint64_t{1} << o.log2_table_size;
  uint64_t offset = 0;
  for (int l = 0; l < o.levels; ++l) {
    HashGridLevel lv;
    // A tiny epsilon keeps N_l = N_max exactly at the last level despite rounding.
    lv.resolution = static_cast<int>(std::floor(o.base_resolution * std::pow(g.growth_, l) + 1e-6));
    const uint64_t vertices =
        static_cast<uint64_t>(lv.resolution + 1) * (lv.resolution + 1) * (lv.resolution + 1);
    lv.dense = vertices <= table;
    lv.size = static_cast<uint32_t>(lv.dense ? vertices : table);
    lv.offset = offset;
    offset += lv.size;
    g.levels_.push_back(lv);
  }
  g.num_rows_ = offset;
  g.params_.assign(g.num_params(), 0.0f);
  return g;
}

void HashGrid::Initialize(std::mt19937_64* rng, float scale) {
  std::uniform_real_distribution<float> u(-scale, scale);
  for (float& p : params_) p = u(*rng);
}

uint32_t HashGrid::RowIndex(int l, uint32_t vx, uint32_t vy, uint32_t vz) const {
  const HashGridLevel& lv = levels_[l];
  if (lv.dense) {
    const uint32_t s = lv.resolution + 1;
    return vx + vy * s + vz * s * s;
  }
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  return (vx ^ (vy * kPrime1) ^ (vz * kPrime2)) & mask;
}

void HashGrid::EncodeLevel(int l, const float* xyz, int n, float* out, int out_stride) const {
  const HashGridLevel& lv = levels_[l];
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  const int F = features_per_level();
  const float* table = params_.data() + lv.offset * F;
  float* o = out + l * F;
  if (F == 2 && EncodeLevelF2Simd(lv.resolution, lv.dense, mask, table, xyz, n, o, out_stride))
    return;
  switch (F) {
    case 1:
      EncodeLevelT<1>(lv, mask, table, xyz, n, o, out_stride);
      break;
    case 2:
      EncodeLevelT<2>(lv, mask, table, xyz, n, o, out_stride);
      break;
    case 4:
      EncodeLevelT<4>(lv, mask, table, xyz, n, o, out_stride);
      break;
    default:
      EncodeLevelT<8>(lv, mask, table, xyz, n, o, out_stride);
      break;
  }
}

void HashGrid::EncodeLevelScalar(int l, const float* xyz, int n, float* out, int out_stride) const {
  const HashGridLevel& lv = levels_[l];
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  const int F = features_per_level();
  const float* table = params_.data() + lv.offset * F;
  float* o = out + l * F;
  switch (F) {
    case 1:
      EncodeLevelT<1>(lv, mask, table, xyz, n, o, out_stride);
      break;
    case 2:
      EncodeLevelT<2>(lv, mask, table, xyz, n, o, out_stride);
      break;
    case 4:
      EncodeLevelT<4>(lv, mask, table, xyz, n, o, out_stride);
      break;
    default:
      EncodeLevelT<8>(lv, mask, table, xyz, n, o, out_stride);
      break;
  }
}

void HashGrid::Encode(const float* xyz, int n, float* out, int out_stride) const {
  // Level-major: one table at a time stays hot in cache.
  for (int l = 0; l < num_levels(); ++l) EncodeLevel(l, xyz, n, out, out_stride);
}

bool HashGrid::MakeHalfTables() {
  half_.clear();
  if (features_per_level() != 2) return false;
  std::vector<uint16_t> h(params_.size());
  if (!FloatToHalf(params_.data(), params_.size(), h.data())) return false;
  half_ = std::move(h);
  return true;
}

void HashGrid::EncodeHalf(const float* xyz, int n, float* out, int out_stride) const {
  if (half_.empty()) return Encode(xyz, n, out, out_stride);
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  for (int l = 0; l < num_levels(); ++l) {
    const HashGridLevel& lv = levels_[l];
    if (!EncodeLevelF2HalfSimd(lv.resolution, lv.dense, mask, half_.data() + lv.offset * 2, xyz, n,
                               out + l * 2, out_stride))
      EncodeLevel(l, xyz, n, out, out_stride);
  }
}

void HashGrid::EncodeWithPositionGradient(const float xyz[3], float* out, float* d_out_d_x) const {
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  const int F = features_per_level();
  const int D = output_dim();
  for (int k = 0; k < D * 3; ++k) d_out_d_x[k] = 0.0f;
  Cell cell;
  for (int l = 0; l < num_levels(); ++l) {
    const HashGridLevel& lv = levels_[l];
    CellCorners(lv, mask, xyz, &cell);
    const float* table = params_.data() + lv.offset * F;
    const float n = static_cast<float>(lv.resolution);
    const float f3[3] = {cell.frac[0], cell.frac[1], cell.frac[2]};
    // Outside [0,1] the position is clamped and the derivative is zero.
    bool inside[3];
    for (int a = 0; a < 3; ++a) inside[a] = xyz[a] >= 0.0f && xyz[a] <= 1.0f;
    for (int f = 0; f < F; ++f) out[l * F + f] = 0.0f;
    for (int c = 0; c < 8; ++c) {
      const int b[3] = {c & 1, (c >> 1) & 1, (c >> 2) & 1};
      float w1[3];
      for (int a = 0; a < 3; ++a) w1[a] = b[a] ? f3[a] : 1.0f - f3[a];
      const float* e = table + static_cast<size_t>(cell.row[c]) * F;
      for (int f = 0; f < F; ++f) {
        out[l * F + f] += cell.w[c] * e[f];
        for (int a = 0; a < 3; ++a) {
          if (!inside[a]) continue;
          const float dw = (b[a] ? 1.0f : -1.0f) * w1[(a + 1) % 3] * w1[(a + 2) % 3] * n;
          d_out_d_x[(l * F + f) * 3 + a] += dw * e[f];
        }
      }
    }
  }
}

void HashGrid::InitGradient(HashGridGradient* g) const {
  g->grad.assign(num_params(), 0.0f);
  g->touched_flag.assign(num_rows_, 0);
  g->touched.assign(num_levels(), {});
}

void HashGrid::AccumulateGradientLevel(int l, const float* xyz, const float* d_out, int n,
                                       int d_stride, HashGridGradient* g) const {
  const HashGridLevel& lv = levels_[l];
  const uint32_t mask = (1u << options_.log2_table_size) - 1u;
  const int F = features_per_level();
  float* grad = g->grad.data() + lv.offset * F;
  uint8_t* flag = g->touched_flag.data() + lv.offset;
  std::vector<uint32_t>* touched = &g->touched[l];
  const float* d = d_out + l * F;
  switch (F) {
    case 1:
      BackwardLevelT<1>(lv, mask, xyz, d, n, d_stride, grad, flag, touched);
      break;
    case 2:
      BackwardLevelT<2>(lv, mask, xyz, d, n, d_stride, grad, flag, touched);
      break;
    case 4:
      BackwardLevelT<4>(lv, mask, xyz, d, n, d_stride, grad, flag, touched);
      break;
    default:
      BackwardLevelT<8>(lv, mask, xyz, d, n, d_stride, grad, flag, touched);
      break;
  }
}

}  // namespace nerfvins::nerf
