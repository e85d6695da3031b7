// nerfvins-eval: ATE / RPE / NEES / recall of an estimated trajectory against
// ground truth. A thin wrapper around nerfvins::eval::RunEval.
#include <CLI/CLI.hpp>
#include <iostream>

#include "tools/eval/run_eval.h"

int main(int argc, char** argv) {
  using namespace nerfvins;
  eval::RunEvalOptions options;
  options.eval.name.clear();  // default: the estimate file's stem
  std::string align = eval::AlignModeName(options.eval.align);
  std::string segments = "1,2,4,8,16";

  CLI::App app(
      "Evaluate an estimated trajectory against ground truth: time association, alignment, "
      "ATE, RPE by travelled distance, NEES (when the estimate has ov_eval covariance "
      "columns) and recall.\nInputs: TUM (t tx ty tz qx qy qz qw [12 covariance terms]) or an "
      "EuRoC state_groundtruth_estimate0 CSV.",
      "nerfvins-eval");
  app.add_option("--est", options.est_path, "estimated trajectory file")->required();
  app.add_option("--gt", options.gt_path, "ground-truth trajectory file")->required();
  app.add_option("--align", align,
                 "alignment of the estimate: posyaw (yaw + translation, the VIO gauge), se3, "
                 "sim3 or none")
      ->capture_default_str();
  app.add_option("--segments", segments, "RPE segment lengths in metres, comma separated")
      ->capture_default_str();
  app.add_option("--max-dt", options.eval.max_dt_s,
                 "association tolerance in seconds (nearest ground-truth stamp)")
      ->capture_default_str();
  app.add_option("--json", options.json_path, "write all numbers (and per-pose errors) as JSON");
  app.add_option("--plot", options.plot_path,
                 "write a PNG: top view after alignment and the position error over time");
  app.add_option("--name", options.eval.name, "label of the estimate (default: file stem)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }

  Result<eval::AlignMode> mode = eval::ParseAlignMode(align);
  if (!mode.ok()) {
    std::cerr << "nerfvins-eval: error: --align: " << mode.status().message() << "\n";
    return 1;
  }
  options.eval.align = *mode;
  Result<std::vector<double>> lengths = eval::ParseNumberList(segments);
  if (!lengths.ok()) {
    std::cerr << "nerfvins-eval: error: --segments: " << lengths.status().message() << "\n";
    return 1;
  }
  options.eval.rpe_segments_m = *lengths;

  Result<eval::EvalReport> report = eval::RunEval(options, std::cout);
  if (!report.ok()) {
    std::cout.flush();
    std::cerr << "nerfvins-eval: error: " << report.status().message() << "\n";
    return 1;
  }
  return 0;
}
