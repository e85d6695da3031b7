// The radiance field: hash encoding -> density MLP -> colour MLP.
//
//   e = enc(x)                              (L F values, hash_grid.h)
//   h = W_d1 relu(W_d0 e)                   (1 + geo_features values)
//   sigma = exp(min(h_0, density_logit_max))                 [1 / model unit]
//   rgb = sigmoid(colour_mlp([h ; SH_16(view direction)]))   [0, 1]
//
// The density MLP has one hidden layer; the colour MLP color_hidden_layers.
// Both have hidden_width units and no biases. The colour MLP sees every
// output of the density MLP (its density logit included) and the 16 real
// spherical-harmonic coefficients of the unit view direction in the map.
//
// NerfField bundles what rendering needs: the model, where it lives in the
// map (SceneSpace), the occupancy grid and the sample spacing.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/hash_grid.h"
#include "plugins/renderer_nerf/mlp.h"
#include "plugins/renderer_nerf/nerf_options.h"
#include "plugins/renderer_nerf/occupancy_grid.h"
#include "plugins/renderer_nerf/scene_space.h"
#include "plugins/renderer_nerf/spherical_harmonics.h"

namespace nerfvins::nerf {

class NerfModel {
 public:
  NerfModel() = default;
  /// Validates the options and allocates zero parameters.
  static Result<NerfModel> Create(const ModelOptions& options);
  /// Random initialization (hash tables U(-1e-4, 1e-4), MLPs He/Glorot).
  void Initialize(uint64_t seed);

  const ModelOptions& options() const { return options_; }
  HashGrid& grid() { return grid_; }
  const HashGrid& grid() const { return grid_; }
  const Mlp& density_mlp() const { return density_mlp_; }
  const Mlp& color_mlp() const { return color_mlp_; }

  /// MLP parameters: density network first, then colour network.
  std::vector<float>& mlp_params() { return mlp_params_; }
  const std::vector<float>& mlp_params() const { return mlp_params_; }
  const float* density_params() const { return mlp_params_.data(); }
  const float* color_params() const { return mlp_params_.data() + density_mlp_.num_params(); }
  size_t color_params_offset() const { return density_mlp_.num_params(); }

  int encoding_dim() const { return grid_.output_dim(); }
  int density_out_dim() const { return density_mlp_.output_dim(); }
  int color_in_dim() const { return color_mlp_.input_dim(); }

  float Sigma(float logit) const {
    const float m = static_cast<float>(options_.density_logit_max);
    return std::exp(logit < m ? logit : m);
  }

 private:
  ModelOptions options_;
  HashGrid grid_;
  Mlp density_mlp_;
  Mlp color_mlp_;
  std::vector<float> mlp_params_;
};

/// Reusable buffers for batched evaluation of the networks (one per thread).
struct EvalBuffers {
  std::vector<float> enc, hidden, dens_out, color_in, rgb, scratch;
  void Reserve(const NerfModel& model, int n);
};

/// sigma of n model points (xyz interleaved) into sigma[n]; raw density-MLP
/// outputs into buffers->dens_out (density_out_dim x n).
void EvalDensity(const NerfModel& model, const float* xyz, int n, float* sigma,
                 EvalBuffers* buffers);

struct NerfField {
  NerfModel model;
  SceneSpace space;
  OccupancyGrid occupancy;
  MarchOptions march;

  /// Rebuilds the occupancy bits with an opacity threshold at the base step:
  /// occupied = density > -ln(1 - alpha) / dt_min (0 < alpha < 1).
  void ApplyOccupancyThreshold(double alpha) {
    occupancy.Rebuild(static_cast<float>(-std::log(1.0 - alpha) / march_params().dt_min));
  }

  MarchParams march_params() const {
    MarchParams p;
    p.dt_min = std::sqrt(3.0f) / static_cast<float>(march.steps_per_diagonal);
    p.dt_max = 16.0f * p.dt_min;
    p.cone_angle = static_cast<float>(march.cone_angle);
    return p;
  }
};

}  // namespace nerfvins::nerf
