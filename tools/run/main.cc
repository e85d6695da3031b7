// nerfvins-run: the MSCKF estimator offline over an EuRoC/ASL dataset, TUM
// trajectory (with ov_eval covariance columns) out. A thin wrapper around
// nerfvins::run::RunEstimator.
#include <CLI/CLI.hpp>
#include <iostream>

#include "tools/run/run.h"

int main(int argc, char** argv) {
  using namespace nerfvins;
  run::RunOptions options;
  std::string init = "static";
  CLI::App app(
      "Run the visual-inertial estimator over an EuRoC/ASL folder (mav0/imu0, mav0/cam0) and "
      "write the trajectory as TUM with the 12 ov_eval covariance columns. Calibration defaults "
      "to <dataset>/kalibr_imucam_chain.yaml and <dataset>/kalibr_imu_chain.yaml (what "
      "nerfvins-sim writes).",
      "nerfvins-run");
  app.add_option("--dataset", options.dataset_dir, "ASL dataset folder (holding mav0/)")
      ->required();
  app.add_option("--calib", options.calib_path, "Kalibr camchain YAML (cam0)");
  app.add_option("--imu-calib", options.imu_calib_path, "Kalibr IMU YAML (imu0)");
  app.add_option("--config", options.config_path,
                 "estimator options YAML, e.g. config/estimator/ar_table.yaml (default: built-in "
                 "defaults)");
  app.add_option("--init", init,
                 "initialization: static (IMU still/jerk detector) or gt (first "
                 "ground-truth state)")
      ->capture_default_str();
  app.add_option("--out", options.out_path, "output TUM trajectory")->required();
  app.add_option("--timing-json", options.timing_json_path, "write per-stage timings as JSON");
  app.add_option("--start", options.start_s, "skip the first seconds of images")
      ->capture_default_str();
  app.add_option("--duration", options.duration_s, "process this many seconds (<= 0: all)")
      ->capture_default_str();
  app.add_option("--threads", options.threads,
                 "OpenCV worker threads (1 keeps all work on the estimator thread)")
      ->capture_default_str();
  app.add_option("--map", options.map_dir,
                 "prior map folder (nerfvins-map build): turns on the NeRF-VINS map update (render "
                 "beside the camera, match, fuse); its options are the preset's `map:` section");
  app.add_option("--renderer", options.renderer,
                 "renderer plugin name or .so path (default: the map's)");
  app.add_option("--renderer-config", options.renderer_config_path, "renderer options YAML file");
  app.add_option(
      "--descriptor", options.descriptor,
      "descriptor plugin: orb, akaze, brisk, kaze, sift, xfeat or a .so path (default: the "
      "preset's map.descriptor, else orb; the preset's map.descriptor_config applies to that "
      "descriptor only)");
  app.add_option("--plugin-dir", options.plugin_dirs,
                 "extra plugin directory, searched first (repeatable)");
  app.add_option("--map-alignment", options.map_alignment,
                 "T_map_world: auto (identity with --init gt; with --init static an error: give "
                 "one of the others), identity, gt-first (an evaluation ablation: from the ground "
                 "truth at the first pose), \"x y z qx qy qz qw [s]\", or a file holding that line")
      ->capture_default_str();
  std::string map_mode;
  app.add_option("--map-mode", map_mode,
                 "override map.synchronous: sync (render + match inline, deterministic) or async "
                 "(worker thread, latest wins)")
      ->check(CLI::IsMember({"sync", "async"}));
  std::vector<double> init_offset;
  app.add_option("--init-offset", init_offset,
                 "with --init gt: add this x y z (m) to the initial position (robustness tests)")
      ->expected(3);
  app.add_flag("--init-zero-bias", options.init_zero_bias,
               "with --init gt: start from zero IMU biases instead of the ground truth's");
  app.add_option("--init-position-sigma", options.init_position_sigma_m,
                 "with --init gt: prior position sigma, m (default: the initializer's)");
  app.add_option("--progress-every", options.progress_every,
                 "progress line every N images (0: none)")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }
  Result<run::InitMode> mode = run::ParseInitMode(init);
  if (!mode.ok()) {
    std::cerr << "nerfvins-run: error: --init: " << mode.status().message() << "\n";
    return 1;
  }
  options.init = *mode;
  if (map_mode == "sync") options.map_synchronous = 1;
  if (map_mode == "async") options.map_synchronous = 0;
  if (init_offset.size() == 3)
    options.init_position_offset_m = Vec3(init_offset[0], init_offset[1], init_offset[2]);
  Result<run::RunSummary> summary = run::RunEstimator(options, std::cerr);
  if (!summary.ok()) {
    std::cerr << "nerfvins-run: error: " << summary.status().message() << "\n";
    return 1;
  }
  std::cout << summary->BriefReport();
  std::cout << "wrote " << summary->num_poses << " poses to " << options.out_path << "\n";
  return 0;
}
