#include "tools/eval/run_eval.h"

#include <filesystem>

#include "server/sensor/io.h"
#include "tools/eval/plot.h"

namespace nerfvins::eval {
namespace {

Result<std::vector<StampedPose>> ReadPoses(const std::string& path, const char* what,
                                           std::ostream& out) {
  Result<std::vector<StampedPose>> poses = ReadTrajectoryAnyFormat(path);
  if (!poses.ok()) return poses.status().WithContext(std::string("reading the ") + what);
  if (poses->empty()) {
    return InvalidArgumentError(std::string("the ") + what + " '" + path + "' has no poses");
  }
  size_t with_cov = 0;
  for (const StampedPose& p : *poses) with_cov += (p.cov_rotation && p.cov_position) ? 1 : 0;
  out << "read " << poses->size() << " " << what << " poses from " << path;
  if (with_cov > 0) out << " (" << with_cov << " with covariance)";
  out << "\n";
  return poses;
}

}  // namespace

Status RunEvalOptions::Validate() const {
  if (est_path.empty()) return InvalidArgumentError("eval.est_path (--est) is required");
  if (gt_path.empty()) return InvalidArgumentError("eval.gt_path (--gt) is required");
  return eval.Validate();
}

Result<EvalReport> RunEval(const RunEvalOptions& options, std::ostream& out) {
  NV_RETURN_IF_ERROR(options.Validate());
  NV_ASSIGN_OR_RETURN(const std::vector<StampedPose> est,
                      ReadPoses(options.est_path, "estimate", out));
  NV_ASSIGN_OR_RETURN(const std::vector<StampedPose> gt,
                      ReadPoses(options.gt_path, "ground-truth", out));
  EvalOptions eval = options.eval;
  if (eval.name.empty()) eval.name = std::filesystem::path(options.est_path).stem().string();
  Result<EvalReport> report = EvaluateTrajectories(est, gt, eval);
  if (!report.ok()) {
    return report.status().WithContext("evaluating '" + options.est_path + "' against '" +
                                       options.gt_path + "'");
  }
  out << "\n" << FormatReport(*report);
  if (!options.json_path.empty()) {
    NV_RETURN_IF_ERROR(WriteJson(options.json_path, *report));
    out << "wrote JSON report " << options.json_path << "\n";
  }
  if (!options.plot_path.empty()) {
    NV_RETURN_IF_ERROR(WriteTrajectoryPlot(options.plot_path, *report));
    out << "wrote plot " << options.plot_path << "\n";
  }
  return report;
}

}  // namespace nerfvins::eval
