// Occupancy grid over the model cube for empty-space skipping (Mueller et
// al. 2022, appendix E.2): R^3 cells, each with a decayed-maximum density
// estimate; a bitfield marks the cells whose density exceeds the threshold,
// and a coarse bitfield (blocks of 8^3 cells) lets the marcher jump over
// empty blocks. Cells that no training camera sees are never occupied.
//
// Cell of a model point p: floor(p * R) per axis; index x + R (y + R z).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace nerfvins::nerf {

class OccupancyGrid {
 public:
  static constexpr int kBlock = 8;  ///< fine cells per coarse block along an axis

  OccupancyGrid() = default;
  /// All cells occupied and visible, density estimates = initial_density.
  explicit OccupancyGrid(int resolution, float initial_density = 0.0f);

  int resolution() const { return resolution_; }
  int num_cells() const { return static_cast<int>(density_.size()); }
  int CellIndex(int x, int y, int z) const { return x + resolution_ * (y + resolution_ * z); }
  void CellCoords(int index, int* x, int* y, int* z) const;

  bool Occupied(int index) const { return (bits_[index >> 6] >> (index & 63)) & 1u; }
  bool BlockOccupied(int bx, int by, int bz) const {
    const int b = bx + blocks_ * (by + blocks_ * bz);
    return (block_bits_[b >> 6] >> (b & 63)) & 1u;
  }
  int blocks() const { return blocks_; }

  std::vector<float>& density() { return density_; }
  const std::vector<float>& density() const { return density_; }
  std::vector<uint8_t>& visible() { return visible_; }
  const std::vector<uint8_t>& visible() const { return visible_; }

  /// Mean density over visible cells.
  double MeanDensity() const;
  /// Rebuilds the bitfields: occupied = visible && density > threshold.
  void Rebuild(float density_threshold);
  /// Sets the bitfields directly (model loading); bits has (R^3 + 63) / 64 words.
  bool SetBits(const std::vector<uint64_t>& bits);
  const std::vector<uint64_t>& bits() const { return bits_; }
  int num_occupied() const { return num_occupied_; }
  double occupied_fraction() const {
    return num_cells() ? double(num_occupied_) / num_cells() : 0.0;
  }

 private:
  void RebuildBlocks();

  int resolution_ = 0;
  int blocks_ = 0;
  std::vector<float> density_;
  std::vector<uint8_t> visible_;
  std::vector<uint64_t> bits_;
  std::vector<uint64_t> block_bits_;
  int num_occupied_ = 0;
};

/// Sample spacing along a model ray.
struct MarchParams {
  float dt_min = 0.0f;       ///< sqrt(3) / steps_per_diagonal
  float dt_max = 0.0f;       ///< 16 dt_min
  float cone_angle = 0.0f;   ///< dt = clamp(t * cone_angle, dt_min, dt_max) when > 0
  float step_factor = 1.0f;  ///< training: coarse-to-fine multiplier of the step
  float StepAt(float t) const {
    if (cone_angle <= 0.0f) return dt_min * step_factor;
    const float dt = t * cone_angle;
    return step_factor * (dt < dt_min ? dt_min : (dt > dt_max ? dt_max : dt));
  }
};

/// Marches from *t towards t_far through occupied cells, emitting up to
/// max_out samples (position along the ray ts[k], spacing dts[k]). Empty
/// cells and empty blocks are skipped by jumping to their exit. On return *t
/// is where the next call continues; the ray is finished when *t >= t_far.
int MarchRay(const OccupancyGrid& grid, const Eigen::Vector3f& o, const Eigen::Vector3f& d,
             float* t, float t_far, const MarchParams& params, int max_out, float* ts, float* dts);

}  // namespace nerfvins::nerf
