// paper_eval: our versions of the NeRF-VINS paper's tables and figures
// (Katragadda et al. 2023, Tables I-IV, Figs. of recall and RPE) on the
// simulated AR-table world, in one call. Issue 7 (tools/paper_eval) and
// the acceptance setup of issue 4.
//
// Protocol:
//   * world: every sequence is simulated with `realism` (default d455: the
//     AR-table rig's camera, IMU and calibration errors, tools/sim/realism.h,
//     lighting day; the estimator then uses the ar_table_d455 presets and the
//     perturbed Kalibr files the sim writes, as a user has them); "clean" is
//     the ideal world of the earlier tables (flat lighting, ar_table presets);
//   * map: the simulated ar_table_01 (default scene, 424x240), keyframes from
//     ground truth; maps built with renderer_mesh (the oracle: the scene
//     itself) and renderer_keyframe (the classical baseline); renderer_nerf
//     when --nerf-map is given (or built with --train-nerf, full mode);
//   * localization: simulated ar_table_02, 03, 04 (default scene), --init gt,
//     evaluated with align none (the map frame is the simulator's world);
//     VIO-only rows are also evaluated with posyaw;
//   * environment change: ar_table_02 simulated with the whiteboard and the
//     table_moved scene (and, in the d455 world, with the evening and lamp
//     lighting), localized against the default-scene map;
//   * all accuracy runs use the map updater's synchronous mode (the same work
//     as the worker thread, inline), so the tables do not depend on the load
//     of the machine; one asynchronous run (mesh + orb on the first
//     localization sequence) measures the real-time behaviour.
//
// Output (--out DIR): sim/<dataset>/ (the simulated datasets), maps/,
// presets/ (the derived estimator presets), runs/<method>/<dataset>.{txt,
// timing.json,meta.json,log}, reloc/<dataset>.{json,txt}, figures/*.png,
// table1..table4.md, results.json, README.md. Every step is skipped when its
// outputs exist (resume) unless `force`; the tables, figures, results.json
// and README.md are rebuilt from the step outputs at every call.
//
// Steps run in phases (sims, maps, runs, relocalization), each phase's
// exclusive steps one by one and then its shared steps `jobs` at a time.
#pragma once

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::bench {

enum class EvalMode { kFull, kQuick, kSmoke };
const char* EvalModeName(EvalMode mode);

/// The worlds paper_eval can simulate (nerfvins-sim --realism).
inline constexpr const char* kRealismD455 = "d455";
inline constexpr const char* kRealismClean = "clean";

struct PaperEvalOptions {
  std::string out_dir;  ///< Required (created).
  EvalMode mode = EvalMode::kFull;
  /// The simulated world: "d455" (default) or "clean". An output folder holds
  /// one world (OUT/world.json); another world there needs --force.
  std::string realism = kRealismD455;
  /// The shared data folder; "" = sim::FindSharedDir() ($NERFVINS_SHARED_DIR, ../shared).
  std::string shared_dir;
  /// The repository root (config/estimator presets); "" = the one this binary was built from.
  std::string source_dir;
  /// A NeRF map of the ar_table_01 world (built from ground truth): turns on
  /// the renderer_nerf rows.
  std::string nerf_map_dir;
  /// Full mode only: build that NeRF map with the nerf renderer's default
  /// preset when none is given.
  bool train_nerf = false;
  /// Table I descriptors; empty = the mode's default (all six).
  std::vector<std::string> descriptors;
  std::vector<std::string> plugin_dirs;  ///< searched first
  uint64_t seed = 1;                     ///< simulator seed
  bool force = false;                    ///< redo steps whose outputs exist
  /// Steps run at once (>= 1). Sims, maps, the Table I and Table IV runs and
  /// the relocalization baseline run `jobs` at a time; the steps whose
  /// timings are reported as this machine's (the Table II / III runs, the
  /// asynchronous real-time run) and the NeRF training (a wall-time cap) run
  /// alone. Accuracy does not depend on it (map updates are synchronous).
  int jobs = 1;
  /// Run no step: rebuild the tables, figures, results.json and README.md
  /// from the step outputs already in out_dir.
  bool report_only = false;

  Status Validate() const;
};

/// One environment change of Table IV: the environment sequence simulated
/// with another scene and/or lighting, localized against the default map.
struct EnvChange {
  std::string name;      ///< column and dataset suffix: <kEnvSequence>_<name>
  std::string scene;     ///< default | whiteboard | table_moved
  std::string lighting;  ///< "" = the world's (day in d455, flat in clean) | evening | lamp
};

/// What one mode runs.
struct EvalPlan {
  std::string realism = kRealismD455;  ///< PaperEvalOptions::realism
  double start_s = 0;                  ///< crop of every simulated sequence
  double duration_s = 0;               ///< <= 0: whole sequence
  std::string map_sequence = "ar_table_01";
  double map_start_s = 0;  ///< crop start of the mapping sequence (duration_s as the others)
  std::vector<std::string> sequences;         ///< localization sequences
  std::vector<std::string> table1_sequences;  ///< Table I runs on these
  /// map.every_n_frames of the Table I runs; 0 = the shipped preset's (as Table II).
  int table1_every_n = 0;
  std::vector<std::string> descriptors;
  std::vector<double> rpe_segments_m;
  int keyframe_target = 300;
  int reloc_every = 10;
  /// Table IV columns: whiteboard, table_moved; d455 adds evening and lamp.
  std::vector<EnvChange> env_changes;
};
EvalPlan MakePlan(const PaperEvalOptions& options);

struct PaperEvalSummary {
  int steps_run = 0;
  int steps_skipped = 0;
  int steps_failed = 0;
  std::vector<std::string> failures;  ///< "step: message"
  double seconds = 0;
};

/// Runs every step (progress lines on `log`), then writes the tables, the
/// figures, results.json and README.md. A failing step is recorded (and
/// shown in the tables) and the others go on; the result is an error only
/// for bad options, missing shared data or plugins, or an unwritable output.
Result<PaperEvalSummary> RunPaperEval(const PaperEvalOptions& options, std::ostream& log);

}  // namespace nerfvins::bench
