// Training of the radiance field from keyframes (the plugin's build_map).
//
// Each iteration draws random rays (a random training keyframe, a random
// pixel centre, the ray through the camera model incl. distortion), marches
// them through the occupancy grid with a random offset in [0, dt) and
// composites the samples (volume_render.h). The loss is the Huber loss of the
// composited RGB against the keyframe pixel, averaged over rays and channels.
// Samples behind the point where T < train.min_transmittance are dropped
// before the colour network runs (their gradient is zero).
//
// Optimizer: Adam (Kingma & Ba 2015) with beta = (beta1, beta2), eps, L2
// weight decay on the MLP weights only, a learning rate constant until the
// progress reaches lr_decay_start and then decaying exponentially to
// lr_final_factor * learning_rate. Progress = max(iterations done /
// iterations, elapsed / max_seconds): a run stopped by its time cap still ends
// on the low learning rate (its result then depends on the machine's speed;
// without a time cap training is deterministic). The hash tables are updated sparsely
// ("lazy" Adam): only the rows a batch touched get their moments and values
// updated, with the global step's bias correction.
//
// Occupancy grid (Mueller et al. 2022, appendix E.2): every visible cell is
// occupied during the warm-up (while the density is still the same
// everywhere, a threshold would prune at random). Afterwards, every
// update_interval iterations all estimates decay by `decay`, and the estimate
// of a cell becomes max(decayed, sigma(random point in the cell)) for every
// visible cell at the first update, then for the occupied cells and a random
// update_fraction of the others. Occupied = density > the threshold density
// -ln(1 - threshold) / dt_min (capped by the mean density at the first update).
// Cells that no training camera sees stay empty.
//
// Determinism: rays are drawn per chunk of chunk_rays with an RNG seeded by
// (seed, iteration, chunk); gradients are reduced in chunk order and the hash
// gradients per level in sample order, so a run is reproducible for a seed
// whatever the number of threads.
#pragma once

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/thread_pool.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/nerf_model.h"
#include "plugins/renderer_nerf/nerf_options.h"

namespace nerfvins::nerf {

/// Progress callback: fraction in [0, 1] and a one-line message; return false to cancel.
using ProgressFn = std::function<bool(double fraction, const std::string& message)>;

/// The scene space for a keyframe set: options.scene.bounds_*, else the
/// keyframes' nerfvins_scene_bounds, else the camera centres grown by
/// scene.margin (aabb); or the NDC of the mean keyframe pose (ndc).
Result<SceneSpace> MakeSceneSpace(const SceneOptions& options, const KeyframeSet& keyframes,
                                  const std::vector<int>& frames);

/// Held-out evaluation of a field on keyframes (rendered with `options`).
struct EvalResult {
  int frames = 0;
  double psnr = 0;  ///< mean over frames of the per-frame PSNR [dB]
  double ssim = 0;  ///< mean over frames of the per-frame SSIM
  double mean_render_ms = 0;
};
Result<EvalResult> EvaluateField(const NerfField& field, const KeyframeSet& keyframes,
                                 const std::vector<int>& frames, const RenderOptions& options,
                                 ThreadPool* pool, const std::string& output_dir = "");

/// CPU milliseconds per stage, summed over threads, accumulated since the start.
struct TrainTiming {
  double march = 0, encode = 0, density_fwd = 0, color_fwd = 0, composite = 0, color_bwd = 0,
         density_bwd = 0, grid_bwd = 0, adam = 0, occupancy = 0;
  double Total() const {
    return march + encode + density_fwd + color_fwd + composite + color_bwd + density_bwd +
           grid_bwd + adam + occupancy;
  }
  std::string ToString(int iterations) const;
};

struct TrainStats {
  int iteration = 0;
  double loss = 0;               ///< last batch
  double psnr = 0;               ///< of the last batch's rays
  int rays = 0;                  ///< last batch
  double samples_per_ray = 0;    ///< marched samples per ray (EMA)
  double kept_per_ray = 0;       ///< samples before termination per ray (EMA)
  double occupied_fraction = 1;  ///< of the occupancy grid
  double learning_rate = 0;
  double step_factor = 1;  ///< coarse-to-fine step multiplier
  TrainTiming timing;
};

class Trainer {
 public:
  /// Splits the keyframes into training / held-out sets, sets up the scene
  /// space, the model (initialized from train.seed) and the occupancy grid.
  static Result<std::unique_ptr<Trainer>> Create(const NerfOptions& options,
                                                 const KeyframeSet* keyframes);
  ~Trainer();

  /// Trains until train.iterations or train.max_seconds, then refreshes the
  /// occupancy grid. `progress` may be empty; returning false cancels
  /// (CANCELLED status; the model so far is kept).
  Status Run(const ProgressFn& progress);
  /// One iteration (exposed for tests).
  Status Step();
  /// Re-evaluates every visible cell at occupancy.final_samples_per_cell points
  /// (threshold capped by the mean density over the visible cells).
  void RefreshOccupancy();

  const TrainStats& stats() const { return stats_; }
  double train_seconds() const { return train_seconds_; }
  bool stopped_by_time() const { return stopped_by_time_; }
  const std::vector<int>& train_frames() const { return train_frames_; }
  const std::vector<int>& heldout_frames() const { return heldout_frames_; }
  NerfField& field() { return field_; }
  const NerfField& field() const { return field_; }
  ThreadPool* pool() { return pool_.get(); }

 private:
  struct Chunk;
  struct Worker;
  Trainer() = default;
  Status Init();
  void ComputeVisibility();
  void UpdateOccupancy(int iteration);
  void ProcessChunk(int chunk, int n_rays, Worker* w);
  /// Training progress in [0, 1]: max(iterations done / iterations, elapsed / max_seconds).
  double Progress() const;
  double LearningRate(double progress) const;
  double StepFactor(double progress) const;

  NerfOptions options_;
  const KeyframeSet* keyframes_ = nullptr;
  std::vector<int> train_frames_, heldout_frames_;
  std::vector<int> frame_bearing_;  // bearing table of each keyframe
  std::vector<BearingTable> bearings_;
  NerfField field_;
  std::unique_ptr<ThreadPool> pool_;
  std::vector<std::unique_ptr<Chunk>> chunks_;
  std::vector<std::unique_ptr<Worker>> workers_;
  HashGridGradient grid_grad_;
  std::vector<float> grid_m_, grid_v_, mlp_m_, mlp_v_, mlp_grad_;
  int iteration_ = 0;
  int adam_step_ = 0;
  TrainStats stats_;
  double train_seconds_ = 0;
  double step_factor_ = 1;
  std::chrono::steady_clock::time_point run_start_;
  bool run_start_valid_ = false;
  bool stopped_by_time_ = false;
};

}  // namespace nerfvins::nerf
