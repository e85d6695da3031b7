// Options of the hash-grid radiance field (renderer plugin "nerf").
//
// One struct per concern, each field with its default, unit and range (the
// defaults are the "default" preset). A YAML
// document maps 1:1 onto NerfOptions (keys as the field names); unknown keys
// are rejected and every error names the key path ("train.iterations must be
// > 0, got -3"). `preset` is applied first, then every other key overrides it.
//
//   preset: default            # demo | default | quality (training budget)
//   threads: 0                 # 0 = hardware concurrency
//   model: {grid: {levels: 16, ...}, hidden_width: 64, ...}
//   scene: {space: aabb, margin: 1.0, bounds_min: [..], bounds_max: [..]}
//   occupancy: {resolution: 128, ...}
//   march: {steps_per_diagonal: 1024, ...}
//   train: {iterations: 6000, ...}
//   render: {background: [0, 0, 0], min_transmittance: 0.01, ...}
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::nerf {

/// Multiresolution hash encoding (Mueller et al. 2022, section 3).
struct HashGridOptions {
  int levels = 16;             ///< L, number of resolution levels, [1, 32]
  int features_per_level = 2;  ///< F, features per entry, one of 1, 2, 4, 8
  int log2_table_size = 18;    ///< T = 2^log2_table_size entries per level, [10, 24]
  int base_resolution = 16;    ///< N_min, coarsest grid resolution, [2, 4096]
  int max_resolution = 1024;   ///< N_max, finest grid resolution, [N_min, 65536]
};

/// The networks on top of the encoding.
struct ModelOptions {
  HashGridOptions grid;
  int hidden_width = 64;          ///< width of every hidden layer, [8, 256], multiple of 4
  int geo_features = 15;          ///< features the density MLP emits besides the density
                                  ///< logit; the colour MLP sees all 1 + geo_features outputs
  int color_hidden_layers = 1;    ///< hidden layers of the colour MLP, [1, 4]
  double density_logit_max = 15;  ///< sigma = exp(min(logit, this)), (0, 30]
};

/// Where the field lives in the map frame.
struct SceneOptions {
  /// "aabb": the field covers an axis-aligned box of the map (isotropically
  /// scaled into the unit cube). "ndc": normalized device coordinates of a
  /// reference camera (forward-facing captures such as LLFF; Mildenhall et al.
  /// 2020, appendix C); the field then covers the reference frustum from
  /// `ndc_near` to infinity.
  std::string space = "aabb";
  /// Box in map metres. Empty: transforms.json's nerfvins_scene_bounds, else
  /// the camera centres grown by `margin`.
  std::vector<double> bounds_min;
  std::vector<double> bounds_max;
  double margin = 1.5;          ///< metres added around the camera centres, >= 0
  double ndc_near = 0.0;        ///< ndc: near plane distance in metres (> 0 when space = ndc)
  double ndc_fov_scale = 1.15;  ///< ndc: widen the reference field of view by this factor, [1, 4]
};

/// Occupancy grid used to skip empty space (Mueller et al. 2022, appendix E.2).
struct OccupancyOptions {
  int resolution = 128;      ///< cells per axis, multiple of 8 in [16, 512]
  int update_interval = 16;  ///< training iterations between updates, >= 1
  double decay = 0.95;       ///< density decay per update, (0, 1]
  double threshold = 0.01;   ///< a cell is occupied if 1 - exp(-sigma dt) > this, (0, 1)
  int warmup_iterations =
      256;  ///< no pruning before; the first update after it sees every cell, >= 0
  double update_fraction = 0.125;  ///< fraction of random cells re-evaluated after warm-up, (0, 1]
  int final_samples_per_cell = 4;  ///< random points per cell in the final grid refresh, [0, 64]
};

/// Sample placement along a ray (shared by training and rendering).
struct MarchOptions {
  int steps_per_diagonal = 512;    ///< base step = sqrt(3) / this (model units), [16, 8192]
  double cone_angle = 0.0;         ///< > 0: dt = clamp(t * cone_angle, dt_min, 16 dt_min), [0, 0.1]
  int max_samples_per_ray = 1024;  ///< cap per ray, [1, 65536]
};

struct TrainOptions {
  int iterations = 6000;        ///< optimizer steps, > 0
  double max_seconds = 720.0;   ///< wall-time cap in seconds (0 = none), >= 0
  int batch_samples = 1 << 15;  ///< target samples per batch (rays adapt to it), >= 256
  int min_batch_rays = 256;     ///< [1, max_batch_rays]
  int max_batch_rays = 8192;    ///< >= min_batch_rays
  int chunk_rays = 32;  ///< rays per parallel task (small: activations stay in L2), [1, 4096]
  double learning_rate = 1e-2;    ///< Adam step size, > 0
  double lr_decay_start = 0.3;    ///< progress (trainer.h) after which the rate decays, [0, 1]
  double lr_final_factor = 0.05;  ///< rate at the end / learning_rate, (0, 1]
  double adam_beta1 = 0.9;        ///< [0, 1)
  double adam_beta2 = 0.99;       ///< [0, 1)
  double adam_eps = 1e-15;        ///< > 0
  double weight_decay = 1e-6;     ///< L2 penalty on MLP weights (not the hash tables), >= 0
  double huber_delta = 0.1;       ///< Huber loss threshold on RGB in [0, 1], > 0
  /// Weight of the distortion loss (Mip-NeRF 360, volume_render.h) per ray,
  /// which removes fog and floaters: sharper depth, fewer samples. Ramps up
  /// linearly over 2 x occupancy.warmup_iterations, [0, 10].
  double distortion_weight = 0.001;
  double min_transmittance = 1e-3;  ///< rays stop contributing below this, [0, 1)
  /// Coarse-to-fine sampling: the step starts at coarse_step_factor x the
  /// base step and shrinks geometrically to 1 x over the first
  /// coarse_step_fraction of the progress (cheap early iterations while free
  /// space is still occupied), [1, 16] and [0, 1].
  double coarse_step_factor = 4.0;
  double coarse_step_fraction = 0.2;
  int holdout_every = 8;        ///< keyframes 0, n, 2n, ... are held out for evaluation (0 = none)
  int eval_max_frames = 0;      ///< evaluate at most this many held-out frames (0 = all)
  std::string eval_output_dir;  ///< if set, held-out renders and ground truth are written here
  int64_t seed = 1;             ///< RNG seed (training is deterministic given seed + options)
  bool progress = true;         ///< progress bar on stderr
};

struct RenderOptions {
  std::vector<double> background = {0.0, 0.0, 0.0};  ///< RGB in [0, 1] behind the field
  double min_transmittance = 0.05;                   ///< early ray termination threshold, [0, 1)
  double min_color_weight = 0.01;  ///< samples with weight below this skip the colour MLP, [0, 1)
  /// "median": z where T crosses 0.5 (robust to fog ahead of surfaces; default) |
  /// "expected": sum w z / opacity.
  std::string depth_mode = "median";
  double min_depth_opacity = 0.5;  ///< depth is 0 (unknown) where opacity is below, [0, 1]
  /// Render step = step_scale x the trained step (fewer samples; the
  /// compositing integrates sigma over the longer intervals), [1, 8].
  double step_scale = 1.0;
  /// Occupancy threshold (opacity at the trained step) used for rendering;
  /// 0 = the grid as trained (train threshold occupancy.threshold). Higher
  /// values skip weakly dense cells (fog ahead of surfaces), [0, 1).
  double occupancy_threshold = 0.0;
  int tile_rays = 256;         ///< rays per parallel task, [16, 65536]
  int max_rounds_samples = 8;  ///< samples per ray per marching round, [1, 256]
  bool log_timing = false;     ///< print a timing breakdown of every render to stderr
  /// "baked": render a baked copy of the field (baked_field.h: density and a
  /// view-independent colour on a fine sparse grid, made once at load_map) |
  /// "exact": evaluate the networks for every sample.
  std::string mode = "baked";
  int bake_subdivision = 3;  ///< baked: fine voxels per occupancy cell along an axis, [1, 8]
  /// baked: cells whose densest point is more transparent than this over one
  /// render step are left out (fog; the cut is capped by the mean density of
  /// the occupied cells, so an all-fog field keeps its densest cells), [0, 1).
  double bake_min_alpha = 0.05;
  /// baked: memory cap of the bricks in MiB; a bake that would exceed it at
  /// bake_subdivision uses the largest subdivision that fits, [1, 65536].
  double bake_max_mb = 384;
};

struct NerfOptions {
  std::string preset = "default";  ///< demo | default | quality
  int threads = 0;                 ///< worker threads, 0 = hardware concurrency, [0, 256]
  ModelOptions model;
  SceneOptions scene;
  OccupancyOptions occupancy;
  MarchOptions march;
  TrainOptions train;
  RenderOptions render;

  /// Checks every field; the message names the key path and the rule broken.
  Status Validate() const;
};

/// Options of a preset ("demo", "default", "quality").
Result<NerfOptions> PresetOptions(const std::string& preset);

/// Parses a YAML document onto `base` (the preset named by `preset:` in the
/// document, if any, replaces `base` first). "" keeps `base`.
Result<NerfOptions> ParseNerfOptions(const std::string& yaml, const NerfOptions& base,
                                     const std::string& origin = "config");

/// The architecture-defining part (model + scene space + march) as YAML, the
/// form stored in the model file header.
std::string ModelOptionsToYaml(const ModelOptions& model, const MarchOptions& march);
Status ParseModelOptionsYaml(const std::string& yaml, ModelOptions* model, MarchOptions* march);

}  // namespace nerfvins::nerf
