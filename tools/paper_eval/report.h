// The paper evaluation's report (tools/paper_eval/README.md, "Outputs"):
// table1..table4.md, figures/*.png, results.json and README.md, written from
// the step outputs that paper_eval.cc has loaded back from disk and evaluated.
// One function per table and figure (report.cc); the same inputs always give
// the same tables, figures and results.json, except the report's own wall
// time, date and load average.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "tools/eval/eval.h"
#include "tools/paper_eval/paper_eval.h"

namespace nerfvins::bench {

/// One estimator run (runs/<method>/<dataset>.*), loaded and evaluated.
struct RunRecord {
  bool have = false;
  std::string error;  ///< why there is no result ("not run", "failed: ...", a read error)
  nlohmann::json timing;
  nlohmann::json meta;  ///< runs/<method>/<dataset>.meta.json (jobs, load averages)
  std::optional<eval::EvalReport> none;    ///< align none (every method)
  std::optional<eval::EvalReport> posyaw;  ///< align posyaw (VIO only)
};

/// The single-shot relocalization baseline on one sequence (reloc/<dataset>.*).
struct RelocRecord {
  bool have = false;
  std::string error;
  nlohmann::json summary;                  ///< reloc/<dataset>.json without its frames
  std::optional<eval::EvalReport> report;  ///< successful frames, align none
  std::vector<double> all_err_cm;          ///< per evaluated frame, +inf when failed
};

/// Everything the report is made of.
struct ReportInput {
  std::filesystem::path out_dir;  ///< the evaluation's --out (the report is written there)
  std::string source_dir;         ///< the repository whose commit the report names
  EvalMode mode = EvalMode::kFull;
  uint64_t seed = 1;
  EvalPlan plan;
  std::string nerf_map;  ///< the NeRF map folder; "" = no renderer_nerf rows
  /// Preset key ("map_sync", "table1_orb", ...) -> the preset file (OUT/presets/).
  std::map<std::string, std::string> presets;
  /// (method, dataset) -> the run; every run of the plan has an entry.
  std::map<std::pair<std::string, std::string>, RunRecord> runs;
  /// Localization sequence -> the relocalization baseline on it.
  std::map<std::string, RelocRecord> reloc;
  std::vector<std::string> failures;  ///< "step: message" of this call
  /// Start of this call (results.json's seconds_this_call).
  std::chrono::steady_clock::time_point call_start = std::chrono::steady_clock::now();
};

/// Writes the tables, the figures (a figure that cannot be drawn is a warning
/// on `log`), results.json and README.md into in.out_dir. Errors: an output
/// file that cannot be written.
Status WriteReport(const ReportInput& in, std::ostream& log);

}  // namespace nerfvins::bench
