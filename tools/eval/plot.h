// Plots of trajectory evaluations, drawn with OpenCV only (white background,
// antialiased lines, Hershey fonts):
//  * RenderTrajectoryPlot: top view (x-y, metres, equal aspect) of the aligned
//    estimate and the ground truth, and the position error over time below.
//  * RenderRecallPlot: recall (% of poses within a position-error threshold)
//    versus the threshold, one curve per method.
//  * RenderBoxplot: grouped boxplots (e.g. RPE per segment length), one box per
//    method in each group. Tukey boxes: quartiles (linear interpolation between
//    order statistics, Hyndman & Fan type 7), whiskers at the most extreme
//    samples within 1.5 IQR of the box, the samples beyond drawn as outliers.
// The Write* functions encode PNG (whatever the file extension) and return a
// Status naming the path on failure.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "nerfvins/sdk/status.h"
#include "tools/eval/eval.h"

namespace nerfvins::eval {

struct TrajectoryPlotOptions {
  int width_px = 1100;   ///< image width, >= 400
  int height_px = 1200;  ///< image height, >= 500 (top view ~70 %, error plot ~30 %)
  std::string title;     ///< default: "<name>: estimate vs ground truth (<align>)"
  Status Validate() const;
};

/// The top view and the error-over-time panel of one evaluation.
Result<cv::Mat> RenderTrajectoryPlot(const EvalReport& report,
                                     const TrajectoryPlotOptions& options = {});
Status WriteTrajectoryPlot(const std::string& path, const EvalReport& report,
                           const TrajectoryPlotOptions& options = {});

/// One method's recall curve: percent[k] of poses have a position error within
/// thresholds_cm[k]. thresholds_cm must be increasing.
struct RecallCurve {
  std::string label;
  std::vector<double> thresholds_cm;
  std::vector<double> percent;
};

/// The recall curve of a report on the given thresholds (e.g. 0..20 cm in
/// 0.5 cm steps for a smooth curve); uses report.trans_err_cm.
RecallCurve MakeRecallCurve(const EvalReport& report, const std::vector<double>& thresholds_cm,
                            const std::string& label = "");

struct PlotOptions {
  int width_px = 1000;  ///< >= 400
  int height_px = 650;  ///< >= 300
  std::string title;
  std::string x_label;  ///< default per plot ("position error threshold [cm]", "segment length")
  std::string y_label;  ///< default per plot ("recall [%]", "error")
  Status Validate() const;
};

Result<cv::Mat> RenderRecallPlot(const std::vector<RecallCurve>& curves,
                                 const PlotOptions& options = {});
Status WriteRecallPlot(const std::string& path, const std::vector<RecallCurve>& curves,
                       const PlotOptions& options = {});

/// One method in a grouped boxplot: samples[g] are its samples in group g.
struct BoxplotSeries {
  std::string label;
  std::vector<std::vector<double>> samples;
};

/// Tukey box statistics of one sample set (see the file comment). count == 0
/// for an empty set (the other fields are then NaN).
struct BoxStats {
  size_t count = 0;
  double q1 = 0, median = 0, q3 = 0;
  double whisker_low = 0, whisker_high = 0;
  std::vector<double> outliers;
};
BoxStats ComputeBoxStats(const std::vector<double>& samples);

/// Which RPE samples MakeRpeBoxplotSeries takes.
enum class RpeQuantity { kTranslationCm, kRotationDeg };

/// One series per report: samples[g] = the report's RPE samples of segment g.
BoxplotSeries MakeRpeBoxplotSeries(const EvalReport& report, RpeQuantity quantity,
                                   const std::string& label = "");

/// group_labels[g] names group g (e.g. "1 m"); every series must have
/// group_labels.size() sample sets. Empty sets are drawn as "n/a".
Result<cv::Mat> RenderBoxplot(const std::vector<std::string>& group_labels,
                              const std::vector<BoxplotSeries>& series,
                              const PlotOptions& options = {});
Status WriteBoxplot(const std::string& path, const std::vector<std::string>& group_labels,
                    const std::vector<BoxplotSeries>& series, const PlotOptions& options = {});

/// Encodes img as PNG and writes it to path (any extension).
Status WritePng(const std::string& path, const cv::Mat& img);

}  // namespace nerfvins::eval
