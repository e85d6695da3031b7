// Multiresolution hash encoding (Mueller, Evans, Schied, Keller: "Instant
// Neural Graphics Primitives with a Multiresolution Hash Encoding", SIGGRAPH
// 2022, section 3), implemented from the paper.
//
// A position x in the unit cube [0,1]^3 is encoded at L levels. Level l has
// the grid resolution
//     N_l = floor(N_min * b^l),   b = exp((ln N_max - ln N_min) / (L - 1))   (eq. 2, 3)
// and a table of feature vectors (F floats each). The 8 grid vertices around
// x * N_l index the table
//   - densely (x + y (N+1) + z (N+1)^2) when the level's (N_l + 1)^3 vertices
//     fit in the table size 2^T (the table then has exactly (N_l+1)^3 rows),
//   - otherwise by the spatial hash (eq. 4)
//       h(v) = (v_x * 1  XOR  v_y * 2654435761  XOR  v_z * 805459861) mod 2^T
//     in 32-bit unsigned arithmetic,
// and the features are interpolated trilinearly with the weights of x * N_l
// inside its cell. The output is the concatenation over levels, level-major:
// out[l * F + f].
//
// Parameters are stored level after level, row-major (entry, feature).
// They are initialized uniformly in [-1e-4, 1e-4] (section 4).
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/nerf_options.h"

namespace nerfvins::nerf {

struct HashGridLevel {
  int resolution = 0;   ///< N_l
  bool dense = false;   ///< dense indexing instead of the hash
  uint32_t size = 0;    ///< table rows of this level
  uint64_t offset = 0;  ///< first row of this level in the parameter array
};

/// The sparse gradient of the tables: a dense gradient array plus, per level,
/// the list of rows touched since the last Clear (each row listed once).
struct HashGridGradient {
  std::vector<float> grad;                     ///< same layout as the parameters
  std::vector<uint8_t> touched_flag;           ///< one per row
  std::vector<std::vector<uint32_t>> touched;  ///< per level: row indices within the level
};

class HashGrid {
 public:
  HashGrid() = default;
  /// Validates the options and lays out the levels (parameters zeroed).
  static Result<HashGrid> Create(const HashGridOptions& options);

  const HashGridOptions& options() const { return options_; }
  int num_levels() const { return static_cast<int>(levels_.size()); }
  int features_per_level() const { return options_.features_per_level; }
  int output_dim() const { return num_levels() * features_per_level(); }
  const HashGridLevel& level(int l) const { return levels_[l]; }
  uint64_t num_rows() const { return num_rows_; }
  uint64_t num_params() const { return num_rows_ * features_per_level(); }
  /// Growth factor b.
  double growth() const { return growth_; }

  std::vector<float>& params() { return params_; }
  const std::vector<float>& params() const { return params_; }

  /// Uniform initialization in [-scale, scale].
  void Initialize(std::mt19937_64* rng, float scale = 1e-4f);

  /// Encodes n positions (xyz interleaved, clamped into [0,1]^3). Sample i's
  /// output_dim() features go to out + i * out_stride.
  void Encode(const float* xyz, int n, float* out, int out_stride) const;
  /// As Encode, one level only (its F features at out + i * out_stride + l * F).
  /// Uses the AVX2 kernel (simd_kernels.h) for F = 2 where available.
  void EncodeLevel(int l, const float* xyz, int n, float* out, int out_stride) const;
  /// A half-precision copy of the tables for rendering (F = 2 and a CPU with
  /// F16C only; otherwise nothing is made and EncodeHalf falls back to the
  /// float tables). Must be remade after the parameters change.
  bool MakeHalfTables();
  bool has_half_tables() const { return !half_.empty(); }
  void DropHalfTables() { half_.clear(); }
  /// Encode from the half tables where present (else as Encode).
  void EncodeHalf(const float* xyz, int n, float* out, int out_stride) const;

  /// The portable scalar implementation of EncodeLevel (reference for tests).
  void EncodeLevelScalar(int l, const float* xyz, int n, float* out, int out_stride) const;

  /// One position with the Jacobian of the output wrt the position,
  /// d_out_d_x (output_dim x 3, row-major). Where a coordinate sits exactly on
  /// a grid plane the one-sided derivative of the upper cell is returned.
  void EncodeWithPositionGradient(const float xyz[3], float* out, float* d_out_d_x) const;

  /// Accumulates d loss / d params of level l given d loss / d out of n samples
  /// (d_out + i * d_stride holds the output_dim() values of sample i) into
  /// `gradient`, marking the touched rows. Levels are independent, so
  /// different levels may run on different threads concurrently.
  void AccumulateGradientLevel(int l, const float* xyz, const float* d_out, int n, int d_stride,
                               HashGridGradient* gradient) const;

  /// Allocates a zero gradient for this grid.
  void InitGradient(HashGridGradient* gradient) const;

  /// Table row (within its level) of integer vertex v at level l.
  uint32_t RowIndex(int l, uint32_t vx, uint32_t vy, uint32_t vz) const;

 private:
  HashGridOptions options_;
  std::vector<HashGridLevel> levels_;
  uint64_t num_rows_ = 0;
  double growth_ = 1.0;
  std::vector<float> params_;
  std::vector<uint16_t> half_;
};

}  // namespace nerfvins::nerf
