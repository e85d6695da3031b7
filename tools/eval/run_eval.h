// RunEval: what `nerfvins-eval` does, as a library call (the main only parses
// the command line). Reads both trajectories with ReadTrajectoryAnyFormat
// (TUM, optionally with the 12 ov_eval covariance columns, or an EuRoC
// state_groundtruth_estimate0 CSV), evaluates them (tools/eval/eval.h), prints
// the table, and optionally writes the JSON report and the PNG plot.
#pragma once

#include <ostream>
#include <string>

#include "nerfvins/sdk/status.h"
#include "tools/eval/eval.h"

namespace nerfvins::eval {

struct RunEvalOptions {
  std::string est_path;   ///< estimate trajectory (required)
  std::string gt_path;    ///< ground-truth trajectory (required)
  std::string json_path;  ///< write the JSON report here when non-empty
  std::string plot_path;  ///< write the PNG plot here when non-empty
  /// Evaluation options; an empty eval.name becomes the estimate file's stem.
  EvalOptions eval;
  Status Validate() const;
};

/// Progress lines and the report table go to `out`. Every failure (unreadable
/// or empty file, no association, degenerate alignment, unwritable output) is
/// returned as a Status naming the file.
Result<EvalReport> RunEval(const RunEvalOptions& options, std::ostream& out);

}  // namespace nerfvins::eval
