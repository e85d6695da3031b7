// build_map of the nerf renderer: trains a field from <map_dir>/transforms.json
// and its images, evaluates it on the held-out keyframes, writes
// <map_dir>/model.nvnerf and reports (BuildReport::ToYaml) the metrics the
// host merges into map.yaml.
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/nerf_options.h"
#include "plugins/renderer_nerf/trainer.h"

namespace nerfvins::nerf {

struct BuildReport {
  std::string preset;
  int iterations = 0;
  double train_seconds = 0;
  bool stopped_by_time = false;
  int train_frames = 0;
  EvalResult heldout;  ///< frames = 0 when nothing was held out
  double eval_seconds = 0;
  double occupied_fraction = 0;
  double final_batch_psnr = 0;
  std::string model_file;
  uint64_t model_bytes = 0;

  /// YAML mapping: psnr_heldout, ssim_heldout, heldout_frames, train_frames,
  /// train_seconds, iterations, preset, ... (psnr/ssim absent without held-out frames).
  std::string ToYaml() const;
  /// One line for logs.
  std::string BriefReport() const;
};

Result<BuildReport> BuildNerfMap(const std::string& map_dir, const NerfOptions& options,
                                 const ProgressFn& progress);

}  // namespace nerfvins::nerf
