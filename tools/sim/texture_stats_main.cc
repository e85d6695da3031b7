// nerfvins-sim-texture-stats: FAST / ORB corner counts and KLT track lengths
// of an ASL dataset (see tools/sim/texture_stats.h).
#include <CLI/CLI.hpp>
#include <cstdio>

#include "tools/sim/texture_stats.h"

int main(int argc, char** argv) {
  nerfvins::sim::TextureStatsOptions o;
  CLI::App app{
      "nerfvins-sim-texture-stats: how trackable a dataset's images are.\n"
      "Mean FAST corners per frame (threshold 20, non-max suppression), their spread over a\n"
      "grid, ORB keypoints per frame, and the mean KLT track length over 30-frame windows\n"
      "(200 good features, pyramidal LK forward with a forward-backward check)."};
  app.add_option("dataset", o.dataset_dir, "folder holding mav0/ (or mav0/ itself)")
      ->required()
      ->check(CLI::ExistingDirectory);
  app.add_option("--frame-stride", o.frame_stride, "FAST/ORB on every n-th frame")
      ->capture_default_str();
  app.add_option("--max-frames", o.max_frames, "use only the first n frames (0 = all)")
      ->capture_default_str();
  app.add_option("--fast-threshold", o.fast_threshold, "cv::FAST threshold")->capture_default_str();
  app.add_option("--klt-features", o.klt_features, "corners per KLT window")->capture_default_str();
  app.add_option("--klt-window", o.klt_window, "frames per KLT window")->capture_default_str();
  app.add_option("--klt-stride", o.klt_window_stride, "frames between KLT window starts")
      ->capture_default_str();
  app.add_option("--fb-threshold", o.fb_threshold_px, "forward-backward error limit, px")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::fprintf(stderr, "[nerfvins-sim-texture-stats] measuring %s ...\n", o.dataset_dir.c_str());
  auto stats = nerfvins::sim::ComputeTextureStats(o);
  if (!stats.ok()) {
    std::fprintf(stderr, "nerfvins-sim-texture-stats: error: %s\n",
                 stats.status().ToString().c_str());
    return 1;
  }
  std::printf("%s", stats->Table().c_str());
  return 0;
}
