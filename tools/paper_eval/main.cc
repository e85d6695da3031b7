// nerfvins-paper-eval: the NeRF-VINS paper's tables and figures on the
// simulated AR-table world (tools/paper_eval/paper_eval.h).
#include <CLI/CLI.hpp>
#include <iostream>

#include "tools/paper_eval/paper_eval.h"

int main(int argc, char** argv) {
  using namespace nerfvins::bench;
  CLI::App app{
      "nerfvins-paper-eval: regenerate our versions of the NeRF-VINS paper's Tables I-IV and "
      "figures on the "
      "simulated AR-table world. Simulates ar_table_01 (the mapping run) and ar_table_02/03/04 "
      "(localization; "
      "ar_table_02 also with the whiteboard and table_moved scenes, and in the d455 world with the "
      "evening and lamp lighting) in the world of --realism (default d455), builds renderer_mesh "
      "and "
      "renderer_keyframe "
      "maps from ground truth, runs VIO only, NeRF-VINS (mesh oracle; nerf with --nerf-map), the "
      "keyframe "
      "baseline, depth-aided NeRF-VINS, the descriptors of Table I and the single-shot PnP "
      "relocalization "
      "baseline, and writes table1..4.md, figures/*.png, results.json and README.md into --out. "
      "Every step is "
      "skipped when its outputs exist (resume); --force redoes them. The full mode runs whole "
      "sequences: about "
      "1 hour on 2 quiet cores with --jobs 2 (its steps add up to 1.7 h, an upper bound for --jobs "
      "1); --quick (20 s segments) about 6 minutes "
      "with --jobs 2, 15 on a loaded machine."};
  PaperEvalOptions o;
  bool quick = false, smoke = false;
  app.add_option("--out", o.out_dir, "output folder (created; reused to resume)")->required();
  app.add_flag("--quick", quick,
               "reduced run: 20 s segments from 10 s, Table I on ar_table_02 only");
  app.add_flag("--smoke", smoke,
               "tiny run for the ctest smoke test: ar_table_02 only, 3 s, descriptors orb + akaze, "
               "all methods");
  app.add_option("--realism", o.realism,
                 "the simulated world: d455 (the AR-table rig's camera, IMU and calibration "
                 "errors, nerfvins-sim --realism d455; estimator presets ar_table_d455 / "
                 "ar_table_map_d455; Table IV adds the evening and lamp lighting) | clean (the "
                 "ideal sensors of the earlier tables; presets ar_table / ar_table_map)")
      ->check(CLI::IsMember({"d455", "clean"}))
      ->capture_default_str();
  app.add_option("--nerf-map", o.nerf_map_dir,
                 "a renderer_nerf map of the ar_table_01 world of --realism (built from ground "
                 "truth): adds the renderer_nerf rows, and Table I runs on its renders");
  app.add_flag("--train-nerf", o.train_nerf,
               "full mode only: build that NeRF map from the simulated ar_table_01 with the nerf "
               "renderer's default preset");
  app.add_option("--descriptors", o.descriptors,
                 "Table I descriptors (default: orb akaze brisk kaze sift xfeat)")
      ->delimiter(',');
  app.add_option("--shared", o.shared_dir,
                 "shared data folder (default: $NERFVINS_SHARED_DIR, else ../shared)");
  app.add_option("--source", o.source_dir,
                 "repository root holding config/estimator (default: the build's source tree)");
  app.add_option("--plugin-dir", o.plugin_dirs, "extra plugin folder, searched first (repeatable)");
  app.add_option("--seed", o.seed, "simulator seed")->capture_default_str();
  app.add_option(
         "--jobs,-j", o.jobs,
         "steps run at once; the timed Table II / III runs and the NeRF training always run alone")
      ->capture_default_str();
  app.add_flag("--force", o.force, "redo every step even when its outputs exist");
  app.add_flag("--report-only", o.report_only,
               "run no step: rebuild the tables, figures, results.json and README.md from the "
               "outputs in --out");
  CLI11_PARSE(app, argc, argv);
  if (quick && smoke) {
    std::cerr << "error: give --quick or --smoke, not both\n";
    return 2;
  }
  o.mode = smoke ? EvalMode::kSmoke : quick ? EvalMode::kQuick : EvalMode::kFull;
  auto r = RunPaperEval(o, std::cout);
  if (!r.ok()) {
    std::cerr << "error: " << r.status().ToString() << "\n";
    return 2;
  }
  std::cout << "paper_eval: " << r->steps_run << " steps run, " << r->steps_skipped << " skipped, "
            << r->steps_failed << " failed in " << static_cast<int>(r->seconds) << " s; results in "
            << o.out_dir << "\n";
  if (r->steps_failed > 0) {
    for (const std::string& f : r->failures) std::cerr << "failed: " << f << "\n";
    return 1;
  }
  return 0;
}
