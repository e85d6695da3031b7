// The nerfvins-nerf command-line tool, as a library (thin main in
// nerf_tool_main.cc):
//   synth   write a synthetic map folder (synthetic_scene.h)
//   llff    convert an LLFF capture into a map folder (llff.h)
//   train   build_map on a map folder (train, evaluate held-out, write model.nvnerf)
//   render  load a model, render the keyframes (optionally save PNGs) and time it
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_nerf/synthetic_scene.h"

namespace nerfvins::nerf {

/// Builds a YAML document from a config file (may be empty) plus "a.b.c=value"
/// overrides (value parsed as YAML), later overrides winning.
Result<std::string> ComposeConfigYaml(const std::string& config_file,
                                      const std::vector<std::string>& overrides);

struct SynthToolOptions {
  std::string out_dir;
  SyntheticSceneOptions scene;
};
Status RunSynth(const SynthToolOptions& o);

struct LlffToolOptions {
  std::string input_dir;
  std::string image_subdir = "images_16";
  std::string out_dir;
};
Status RunLlffConvert(const LlffToolOptions& o);

struct TrainToolOptions {
  std::string map_dir;
  std::string config_file;
  std::vector<std::string> overrides;
  std::string metrics_out;  ///< write the metrics YAML here (optional)
};
Status RunTrain(const TrainToolOptions& o);

struct RenderToolOptions {
  std::string map_dir;
  std::string config_file;
  std::vector<std::string> overrides;
  std::string out_dir;  ///< PNGs of rendered keyframes (optional)
  int repeat = 5;       ///< renders per keyframe for timing
  int max_frames = 10;
  double scale = 1.0;  ///< render at this fraction of the keyframe resolution
};
Status RunRender(const RenderToolOptions& o);

}  // namespace nerfvins::nerf
