#include "plugins/renderer_nerf/occupancy_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nerfvins::nerf {

OccupancyGrid::OccupancyGrid(int resolution, float initial_density)
    : resolution_(resolution), blocks_((resolution + kBlock - 1) / kBlock) {
  const size_t n = static_cast<size_t>(resolution) * resolution * resolution;
  density_.assign(n, initial_density);
  visible_.assign(n, 1);
  bits_.assign((n + 63) / 64, ~uint64_t{0});
  if (n % 64) bits_.back() = (uint64_t{1} << (n % 64)) - 1;
  num_occupied_ = static_cast<int>(n);
  RebuildBlocks();
}

void OccupancyGrid::CellCoords(int index, int* x, int* y, int* z) const {
  *x = index % resolution_;
  *y = (index / resolution_) % resolution_;
  *z = index / (resolution_ * resolution_);
}

double OccupancyGrid::MeanDensity() const {
  double sum = 0.0;
  size_t count = 0;
  for (size_t i = 0; i < density_.size(); ++i) {
    if (!visible_[i]) continue;
    sum += density_[i];
    ++count;
  }
  return count ? sum / count : 0.0;
}

void OccupancyGrid::Rebuild(float threshold) {
  std::fill(bits_.begin(), bits_.end(), 0);
  int count = 0;
  for (size_t i = 0; i < density_.size(); ++i) {
    if (visible_[i] && density_[i] > threshold) {
      bits_[i >> 6] |= uint64_t{1} << (i & 63);
      ++count;
    }
  }
  num_occupied_ = count;
  RebuildBlocks();
}

bool OccupancyGrid::SetBits(const std::vector<uint64_t>& bits) {
  if (bits.size() != bits_.size()) return false;
  bits_ = bits;
  int count = 0;
  for (int i = 0; i < num_cells(); ++i) count += Occupied(i);
  num_occupied_ = count;
  RebuildBlocks();
  return true;
}

void OccupancyGrid::RebuildBlocks() {
  const int nb = blocks_ * blocks_ * blocks_;
  block_bits_.assign((nb + 63) / 64, 0);
  for (int z = 0; z < resolution_; ++z)
    for (int y = 0; y < resolution_; ++y)
      for (int x = 0; x < resolution_; ++x) {
        if (!Occupied(CellIndex(x, y, z))) continue;
        const int b = x / kBlock + blocks_ * (y / kBlock + blocks_ * (z / kBlock));
        block_bits_[b >> 6] |= uint64_t{1} << (b & 63);
      }
}

namespace {

// Distance along d from p to the exit of the axis-aligned cell of size `size`
// containing p (cell coordinates c = floor(p / size)).
inline float CellExit(const float p[3], const float inv_d[3], const int c[3], float size) {
  float best = std::numeric_limits<float>::max();
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(inv_d[a])) continue;
    const float bound =
        (inv_d[a] > 0.0f ? static_cast<float>(c[a] + 1) : static_cast<float>(c[a])) * size;
    const float dist = (bound - p[a]) * inv_d[a];
    best = std::min(best, dist);
  }
  return std::max(best, 0.0f);
}

}  // namespace

int MarchRay(const OccupancyGrid& grid, const Eigen::Vector3f& o, const Eigen::Vector3f& d,
             float* t_io, float t_far, const MarchParams& params, int max_out, float* ts,
             float* dts) {
  const int R = grid.resolution();
  const float Rf = static_cast<float>(R);
  const float cell = 1.0f / Rf;
  const float block = cell * OccupancyGrid::kBlock;
  const float inv_d[3] = {1.0f / d.x(), 1.0f / d.y(), 1.0f / d.z()};
  // Skips land a hair past the boundary so the next cell is the new one.
  const float eps = 1e-4f * cell;
  float t = *t_io;
  int count = 0;
  while (t < t_far && count < max_out) {
    const float p[3] = {o.x() + t * d.x(), o.y() + t * d.y(), o.z() + t * d.z()};
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = std::min(std::max(static_cast<int>(p[a] * Rf), 0), R - 1);
    const int b[3] = {c[0] / OccupancyGrid::kBlock, c[1] / OccupancyGrid::kBlock,
                      c[2] / OccupancyGrid::kBlock};
    if (!grid.BlockOccupied(b[0], b[1], b[2])) {
      t += CellExit(p, inv_d, b, block) + eps;
      continue;
    }
    const float exit = t + CellExit(p, inv_d, c, cell);
    if (!grid.Occupied(grid.CellIndex(c[0], c[1], c[2]))) {
      t = exit + eps;
      continue;
    }
    // Every step up to the exit of this occupied cell, without re-indexing.
    do {
      const float dt = params.StepAt(t);
      ts[count] = t;
      dts[count] = dt;
      ++count;
      t += dt;
    } while (t < exit && t < t_far && count < max_out);
  }
  *t_io = t;
  return count;
}

}  // namespace nerfvins::nerf
