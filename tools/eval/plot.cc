#include "tools/eval/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kShift = 4;  // sub-pixel bits for antialiased drawing
constexpr double kSub = 1 << kShift;

const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kText(35, 35, 35);
const cv::Scalar kAxis(70, 70, 70);
const cv::Scalar kGrid(228, 228, 228);
const cv::Scalar kGtColor(60, 60, 60);

// The "tab10" palette, in BGR.
const cv::Scalar kPalette[] = {{180, 119, 31},  {14, 127, 255}, {44, 160, 44},   {40, 39, 214},
                               {189, 103, 148}, {75, 86, 140},  {194, 119, 227}, {127, 127, 127},
                               {34, 189, 188},  {207, 190, 23}};
cv::Scalar PaletteColor(size_t i) { return kPalette[i % (sizeof(kPalette) / sizeof(kPalette[0]))]; }

cv::Scalar Tint(const cv::Scalar& c, double alpha) {
  return cv::Scalar(alpha * c[0] + (1 - alpha) * 255, alpha * c[1] + (1 - alpha) * 255,
                    alpha * c[2] + (1 - alpha) * 255);
}

std::string Fmt(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, v);
  return buf;
}

// ---- Text ---------------------------------------------------------------------

enum class HAlign { kLeft, kCenter, kRight };
enum class VAlign { kTop, kMiddle, kBottom };

cv::Size TextSize(const std::string& s, double scale, int thickness) {
  int baseline = 0;
  return cv::getTextSize(s, kFont, scale, thickness, &baseline);
}

void Text(cv::Mat& img, const std::string& s, cv::Point anchor, double scale,
          const cv::Scalar& color, int thickness = 1, HAlign h = HAlign::kLeft,
          VAlign v = VAlign::kBottom) {
  const cv::Size sz = TextSize(s, scale, thickness);
  int x = anchor.x, y = anchor.y;
  if (h == HAlign::kCenter) x -= sz.width / 2;
  if (h == HAlign::kRight) x -= sz.width;
  if (v == VAlign::kTop) y += sz.height;
  if (v == VAlign::kMiddle) y += sz.height / 2;
  cv::putText(img, s, cv::Point(x, y), kFont, scale, color, thickness, cv::LINE_AA);
}

// Text rotated 90 degrees counter-clockwise, centred on `center`.
void VerticalText(cv::Mat& img, const std::string& s, cv::Point center, double scale,
                  const cv::Scalar& color, int thickness = 1) {
  int baseline = 0;
  const cv::Size sz = cv::getTextSize(s, kFont, scale, thickness, &baseline);
  cv::Mat tile(sz.height + baseline + 4, sz.width + 4, img.type(), kWhite);
  cv::putText(tile, s, cv::Point(2, sz.height + 2), kFont, scale, color, thickness, cv::LINE_AA);
  cv::Mat rotated;
  cv::rotate(tile, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect roi(center.x - rotated.cols / 2, center.y - rotated.rows / 2, rotated.cols,
               rotated.rows);
  roi &= cv::Rect(0, 0, img.cols, img.rows);
  if (roi.width <= 0 || roi.height <= 0) return;
  cv::Mat dst = img(roi);
  const cv::Rect src_roi(roi.x - (center.x - rotated.cols / 2),
                         roi.y - (center.y - rotated.rows / 2), roi.width, roi.height);
  cv::min(dst, rotated(src_roi), dst);  // dark text over a light background
}

// ---- Axes ---------------------------------------------------------------------

struct Axes {
  cv::Rect box;  // the data area in pixels
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;

  cv::Point2d Px(double x, double y) const {
    return {box.x + (x - x0) / (x1 - x0) * box.width,
            box.y + box.height - (y - y0) / (y1 - y0) * box.height};
  }
  cv::Point Fixed(double x, double y) const { return ToFixed(Px(x, y)); }
  static cv::Point ToFixed(const cv::Point2d& p) {
    return {static_cast<int>(std::lround(p.x * kSub)), static_cast<int>(std::lround(p.y * kSub))};
  }
};

void Line(cv::Mat& img, const cv::Point2d& a, const cv::Point2d& b, const cv::Scalar& color,
          int thickness) {
  cv::line(img, Axes::ToFixed(a), Axes::ToFixed(b), color, thickness, cv::LINE_AA, kShift);
}

void DashedLine(cv::Mat& img, const cv::Point2d& a, const cv::Point2d& b, const cv::Scalar& color,
                int thickness, double dash = 9.0, double gap = 6.0) {
  const cv::Point2d d = b - a;
  const double len = std::hypot(d.x, d.y);
  if (len <= 0) return;
  const cv::Point2d u = d / len;
  for (double s = 0; s < len; s += dash + gap) {
    Line(img, a + u * s, a + u * std::min(len, s + dash), color, thickness);
  }
}

void Polyline(cv::Mat& img, const Axes& ax, const std::vector<double>& xs,
              const std::vector<double>& ys, const cv::Scalar& color, int thickness) {
  std::vector<cv::Point> pts;
  pts.reserve(xs.size());
  for (size_t i = 0; i < xs.size(); ++i) {
    const cv::Point p = ax.Fixed(xs[i], ys[i]);
    if (pts.empty() || p != pts.back()) pts.push_back(p);
  }
  if (pts.size() == 1) {
    cv::circle(img, pts[0], static_cast<int>(thickness * kSub), color, cv::FILLED, cv::LINE_AA,
               kShift);
    return;
  }
  const std::vector<std::vector<cv::Point>> polys = {pts};
  cv::polylines(img, polys, false, color, thickness, cv::LINE_AA, kShift);
}

// A "nice" tick step (1, 2, 2.5 or 5 times a power of ten) for ~target ticks.
double NiceStep(double range, int target) {
  if (!(range > 0)) return 1.0;
  const double raw = range / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    if (raw <= m * mag * (1 + 1e-9)) return m * mag;
  }
  return 10.0 * mag;
}

std::vector<double> Ticks(double lo, double hi, double step) {
  std::vector<double> t;
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double v = first; v <= hi + 1e-9 * step && t.size() < 200; v += step) {
    t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  }
  return t;
}

std::string TickLabel(double v, double step) {
  int decimals = 0;
  while (decimals < 6) {
    const double scaled = step * std::pow(10.0, decimals);
    if (std::abs(scaled - std::round(scaled)) < 1e-6 * std::max(1.0, scaled)) break;
    ++decimals;
  }
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s.find_first_not_of("-0.") == std::string::npos) s = decimals ? s.substr(s[0] == '-') : "0";
  return s;
}

struct AxisSpec {
  double step = 1;
  std::vector<double> ticks;
  std::vector<std::string> labels;  // overrides the numeric labels when non-empty
};

// Grid, frame, ticks and labels. Call before drawing data (the grid is behind).
void DrawAxesFrame(cv::Mat& img, const Axes& ax, const AxisSpec& xs, const AxisSpec& ys,
                   const std::string& x_label, const std::string& y_label, bool x_grid = true) {
  const double tick_scale = 0.48;
  for (size_t i = 0; i < xs.ticks.size(); ++i) {
    const cv::Point2d p = ax.Px(xs.ticks[i], ax.y0);
    if (x_grid)
      Line(img, {p.x, double(ax.box.y)}, {p.x, double(ax.box.y + ax.box.height)}, kGrid, 1);
    Line(img, {p.x, double(ax.box.y + ax.box.height)}, {p.x, ax.box.y + ax.box.height + 5.0}, kAxis,
         1);
    const std::string label = xs.labels.empty() ? TickLabel(xs.ticks[i], xs.step) : xs.labels[i];
    Text(img, label, cv::Point(int(std::lround(p.x)), ax.box.y + ax.box.height + 9), tick_scale,
         kText, 1, HAlign::kCenter, VAlign::kTop);
  }
  int max_label_w = 0;
  for (size_t i = 0; i < ys.ticks.size(); ++i) {
    const cv::Point2d p = ax.Px(ax.x0, ys.ticks[i]);
    Line(img, {double(ax.box.x), p.y}, {double(ax.box.x + ax.box.width), p.y}, kGrid, 1);
    Line(img, {ax.box.x - 5.0, p.y}, {double(ax.box.x), p.y}, kAxis, 1);
    const std::string label = ys.labels.empty() ? TickLabel(ys.ticks[i], ys.step) : ys.labels[i];
    max_label_w = std::max(max_label_w, TextSize(label, tick_scale, 1).width);
    Text(img, label, cv::Point(ax.box.x - 9, int(std::lround(p.y))), tick_scale, kText, 1,
         HAlign::kRight, VAlign::kMiddle);
  }
  cv::rectangle(img, ax.box, kAxis, 1, cv::LINE_8);
  const double label_scale = 0.55;
  if (!x_label.empty()) {
    Text(img, x_label, cv::Point(ax.box.x + ax.box.width / 2, ax.box.y + ax.box.height + 34),
         label_scale, kText, 1, HAlign::kCenter, VAlign::kTop);
  }
  if (!y_label.empty()) {
    VerticalText(img, y_label, cv::Point(ax.box.x - max_label_w - 26, ax.box.y + ax.box.height / 2),
                 label_scale, kText);
  }
}

enum class LegendKind { kLine, kDashed, kBox };
struct LegendEntry {
  std::string label;
  cv::Scalar color;
  LegendKind kind = LegendKind::kLine;
};

// Draws the legend in the corner of the axes box that covers the fewest of
// `occupied` (pixel positions of the data).
void DrawLegend(cv::Mat& img, const Axes& ax, const std::vector<LegendEntry>& entries,
                const std::vector<cv::Point2d>& occupied) {
  if (entries.empty()) return;
  const double scale = 0.5;
  int text_w = 0;
  for (const auto& e : entries) text_w = std::max(text_w, TextSize(e.label, scale, 1).width);
  const int row_h = 24, swatch_w = 34, pad = 10;
  const cv::Size size(pad + swatch_w + 8 + text_w + pad, pad + row_h * int(entries.size()) + 2);
  const int m = 12;
  const cv::Point corners[4] = {
      {ax.box.x + ax.box.width - size.width - m, ax.box.y + m},
      {ax.box.x + m, ax.box.y + m},
      {ax.box.x + ax.box.width - size.width - m, ax.box.y + ax.box.height - size.height - m},
      {ax.box.x + m, ax.box.y + ax.box.height - size.height - m}};
  int best = 0;
  size_t best_count = std::numeric_limits<size_t>::max();
  for (int c = 0; c < 4; ++c) {
    const cv::Rect2d r(corners[c].x, corners[c].y, size.width, size.height);
    size_t count = 0;
    for (const auto& p : occupied) count += r.contains(p) ? 1 : 0;
    if (count < best_count) {
      best_count = count;
      best = c;
    }
  }
  const cv::Rect rect(corners[best], size);
  cv::rectangle(img, rect, kWhite, cv::FILLED);
  cv::rectangle(img, rect, cv::Scalar(190, 190, 190), 1);
  for (size_t i = 0; i < entries.size(); ++i) {
    const double y = rect.y + pad + row_h * (i + 0.5);
    const double x0 = rect.x + pad, x1 = x0 + swatch_w;
    const LegendEntry& e = entries[i];
    if (e.kind == LegendKind::kLine) Line(img, {x0, y}, {x1, y}, e.color, 2);
    if (e.kind == LegendKind::kDashed) DashedLine(img, {x0, y}, {x1, y}, e.color, 2, 7, 4);
    if (e.kind == LegendKind::kBox) {
      const cv::Rect box(int(x0 + 6), int(y - 7), swatch_w - 12, 14);
      cv::rectangle(img, box, Tint(e.color, 0.4), cv::FILLED);
      cv::rectangle(img, box, e.color, 1);
    }
    Text(img, e.label, cv::Point(int(x1 + 8), int(std::lround(y))), scale, kText, 1, HAlign::kLeft,
         VAlign::kMiddle);
  }
}

void DrawTitle(cv::Mat& img, const std::string& title, const std::string& subtitle) {
  Text(img, title, cv::Point(img.cols / 2, 18), 0.72, kText, 2, HAlign::kCenter, VAlign::kTop);
  if (!subtitle.empty()) {
    Text(img, subtitle, cv::Point(img.cols / 2, 50), 0.5, cv::Scalar(90, 90, 90), 1,
         HAlign::kCenter, VAlign::kTop);
  }
}

Status CheckSize(const char* what, int w, int h, int min_w, int min_h) {
  if (w < min_w || h < min_h || w > 20000 || h > 20000) {
    return InvalidArgumentError(std::string(what) + ": the image size must be at least " +
                                std::to_string(min_w) + "x" + std::to_string(min_h) +
                                " and at most 20000x20000, got " + std::to_string(w) + "x" +
                                std::to_string(h));
  }
  return Status::Ok();
}

double Quantile(const std::vector<double>& sorted, double p) {
  const double h = (sorted.size() - 1) * p;
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(sorted.size() - 1, lo + 1);
  return sorted[lo] + (h - lo) * (sorted[hi] - sorted[lo]);
}

}  // namespace

// ---- Options --------------------------------------------------------------------

Status TrajectoryPlotOptions::Validate() const {
  return CheckSize("plot.trajectory", width_px, height_px, 400, 500);
}

Status PlotOptions::Validate() const { return CheckSize("plot", width_px, height_px, 400, 300); }

// ---- Trajectory plot ----------------------------------------------------------------

Result<cv::Mat> RenderTrajectoryPlot(const EvalReport& r, const TrajectoryPlotOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  const size_t n = r.p_gt.size();
  if (n == 0 || r.p_est_aligned.size() != n || r.t_s.size() != n || r.trans_err_cm.size() != n) {
    return InvalidArgumentError(
        "trajectory plot: the report has no (or inconsistent) per-pose data");
  }
  cv::Mat img(options.height_px, options.width_px, CV_8UC3, kWhite);
  const std::string title = options.title.empty() ? r.name + ": estimate vs ground truth (" +
                                                        AlignModeName(r.align) + " alignment)"
                                                  : options.title;
  const std::string subtitle = "ATE position RMSE " + Fmt("%.3f", r.ate_trans_cm.rmse) +
                               " cm, orientation RMSE " + Fmt("%.3f", r.ate_rot_deg.rmse) +
                               " deg  |  " + std::to_string(n) + " poses, " +
                               Fmt("%.2f", r.gt_length_m) + " m travelled";
  DrawTitle(img, title, subtitle);

  const int left = 95, right = 30, top = 80;
  const int width = options.width_px - left - right;
  const int bottom_h = std::max(120, int(0.2 * options.height_px));
  const int top_h = options.height_px - top - 75 - bottom_h - 70;

  // -- Top view, equal aspect.
  Axes tv;
  tv.box = cv::Rect(left, top, width, top_h);
  double xmin = r.p_gt[0].x(), xmax = xmin, ymin = r.p_gt[0].y(), ymax = ymin;
  for (size_t i = 0; i < n; ++i) {
    for (const Vec3* p : {&r.p_gt[i], &r.p_est_aligned[i]}) {
      xmin = std::min(xmin, p->x());
      xmax = std::max(xmax, p->x());
      ymin = std::min(ymin, p->y());
      ymax = std::max(ymax, p->y());
    }
  }
  const double span = std::max({xmax - xmin, ymax - ymin, 0.1});
  const double pad = 0.06 * span;
  const double mpp = std::max((xmax - xmin + 2 * pad) / width, (ymax - ymin + 2 * pad) / top_h);
  const double cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
  tv.x0 = cx - 0.5 * width * mpp;
  tv.x1 = cx + 0.5 * width * mpp;
  tv.y0 = cy - 0.5 * top_h * mpp;
  tv.y1 = cy + 0.5 * top_h * mpp;
  AxisSpec tx, ty;
  tx.step = ty.step =
      NiceStep(std::max(tv.x1 - tv.x0, tv.y1 - tv.y0), std::max(4, std::max(width, top_h) / 110));
  tx.ticks = Ticks(tv.x0, tv.x1, tx.step);
  ty.ticks = Ticks(tv.y0, tv.y1, ty.step);
  DrawAxesFrame(img, tv, tx, ty, "x [m]", "y [m]");

  std::vector<double> gx(n), gy(n), ex(n), ey(n);
  std::vector<cv::Point2d> occupied;
  occupied.reserve(2 * n);
  for (size_t i = 0; i < n; ++i) {
    gx[i] = r.p_gt[i].x();
    gy[i] = r.p_gt[i].y();
    ex[i] = r.p_est_aligned[i].x();
    ey[i] = r.p_est_aligned[i].y();
    occupied.push_back(tv.Px(gx[i], gy[i]));
    occupied.push_back(tv.Px(ex[i], ey[i]));
  }
  const cv::Scalar est_color = PaletteColor(0);
  Polyline(img, tv, gx, gy, kGtColor, 2);
  Polyline(img, tv, ex, ey, est_color, 2);
  cv::circle(img, tv.Fixed(gx[0], gy[0]), int(5 * kSub), kGtColor, cv::FILLED, cv::LINE_AA, kShift);
  cv::circle(img, tv.Fixed(ex[0], ey[0]), int(5 * kSub), est_color, 2, cv::LINE_AA, kShift);
  DrawLegend(img, tv,
             {{"ground truth", kGtColor, LegendKind::kLine},
              {r.name + " (aligned)", est_color, LegendKind::kLine}},
             occupied);

  // -- Position error over time.
  Axes et;
  et.box = cv::Rect(left, top + top_h + 75, width, bottom_h);
  std::vector<double> ts(n);
  double emax = 0.0;
  for (size_t i = 0; i < n; ++i) {
    ts[i] = r.t_s[i] - r.t_s[0];
    emax = std::max(emax, r.trans_err_cm[i]);
  }
  et.x0 = 0.0;
  et.x1 = std::max(ts.back(), 1e-3);
  AxisSpec ex_spec, ey_spec;
  ex_spec.step = NiceStep(et.x1, std::max(4, width / 110));
  ex_spec.ticks = Ticks(et.x0, et.x1, ex_spec.step);
  ey_spec.step = NiceStep(std::max(emax, 1e-3) * 1.08, 4);
  et.y0 = 0.0;
  et.y1 = std::ceil(std::max(emax, 1e-3) * 1.08 / ey_spec.step) * ey_spec.step;
  ey_spec.ticks = Ticks(et.y0, et.y1, ey_spec.step);
  DrawAxesFrame(img, et, ex_spec, ey_spec, "time since start [s]", "position error [cm]");
  const cv::Scalar err_color = PaletteColor(3);
  Polyline(img, et, ts, r.trans_err_cm, err_color, 2);
  std::vector<cv::Point2d> err_occupied;
  for (size_t i = 0; i < n; ++i) err_occupied.push_back(et.Px(ts[i], r.trans_err_cm[i]));
  std::vector<LegendEntry> legend = {{"position error", err_color, LegendKind::kLine}};
  if (std::isfinite(r.ate_trans_cm.rmse)) {
    const double y = r.ate_trans_cm.rmse;
    DashedLine(img, et.Px(et.x0, y), et.Px(et.x1, y), kGtColor, 1);
    legend.push_back({"RMSE " + Fmt("%.3f", y) + " cm", kGtColor, LegendKind::kDashed});
  }
  DrawLegend(img, et, legend, err_occupied);
  return img;
}

Status WriteTrajectoryPlot(const std::string& path, const EvalReport& report,
                           const TrajectoryPlotOptions& options) {
  NV_ASSIGN_OR_RETURN(const cv::Mat img, RenderTrajectoryPlot(report, options));
  return WritePng(path, img);
}

// ---- Recall curves ----------------------------------------------------------------

RecallCurve MakeRecallCurve(const EvalReport& report, const std::vector<double>& thresholds_cm,
                            const std::string& label) {
  RecallCurve c;
  c.label = label.empty() ? report.name : label;
  c.thresholds_cm = thresholds_cm;
  c.percent = RecallPercent(report.trans_err_cm, thresholds_cm);
  return c;
}

Result<cv::Mat> RenderRecallPlot(const std::vector<RecallCurve>& curves,
                                 const PlotOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (curves.empty()) return InvalidArgumentError("recall plot: no curves given");
  double xmax = 0.0;
  for (size_t c = 0; c < curves.size(); ++c) {
    const RecallCurve& rc = curves[c];
    if (rc.thresholds_cm.empty() || rc.thresholds_cm.size() != rc.percent.size()) {
      return InvalidArgumentError("recall plot: curve " + std::to_string(c) + " ('" + rc.label +
                                  "') has " + std::to_string(rc.thresholds_cm.size()) +
                                  " thresholds and " + std::to_string(rc.percent.size()) +
                                  " percentages (need the same, > 0)");
    }
    for (size_t k = 0; k < rc.thresholds_cm.size(); ++k) {
      const double t = rc.thresholds_cm[k], p = rc.percent[k];
      if (!std::isfinite(t) || t < 0 || !std::isfinite(p) || p < 0 || p > 100 ||
          (k > 0 && t <= rc.thresholds_cm[k - 1])) {
        return InvalidArgumentError("recall plot: curve " + std::to_string(c) + " ('" + rc.label +
                                    "') point " + std::to_string(k) +
                                    ": thresholds must be finite, >= 0 and increasing, "
                                    "percentages in [0, 100]");
      }
      xmax = std::max(xmax, t);
    }
  }
  cv::Mat img(options.height_px, options.width_px, CV_8UC3, kWhite);
  DrawTitle(img, options.title.empty() ? "Recall" : options.title, "");
  Axes ax;
  ax.box = cv::Rect(95, 60, options.width_px - 95 - 30, options.height_px - 60 - 75);
  AxisSpec xs, ys;
  xs.step = NiceStep(std::max(xmax, 1e-3), std::max(4, ax.box.width / 100));
  ax.x0 = 0.0;
  ax.x1 = std::ceil(std::max(xmax, 1e-3) / xs.step - 1e-9) * xs.step;
  xs.ticks = Ticks(ax.x0, ax.x1, xs.step);
  ax.y0 = 0.0;
  ax.y1 = 100.0;
  ys.step = ax.box.height >= 300 ? 10.0 : 20.0;
  ys.ticks = Ticks(0.0, 100.0, ys.step);
  DrawAxesFrame(img, ax, xs, ys,
                options.x_label.empty() ? "position error threshold [cm]" : options.x_label,
                options.y_label.empty() ? "poses within threshold [%]" : options.y_label);
  std::vector<LegendEntry> legend;
  std::vector<cv::Point2d> occupied;
  for (size_t c = 0; c < curves.size(); ++c) {
    const RecallCurve& rc = curves[c];
    const cv::Scalar color = PaletteColor(c);
    Polyline(img, ax, rc.thresholds_cm, rc.percent, color, 2);
    const bool markers = rc.thresholds_cm.size() <= 40;
    for (size_t k = 0; k < rc.thresholds_cm.size(); ++k) {
      const cv::Point2d p = ax.Px(rc.thresholds_cm[k], rc.percent[k]);
      occupied.push_back(p);
      if (markers)
        cv::circle(img, Axes::ToFixed(p), int(3.5 * kSub), color, cv::FILLED, cv::LINE_AA, kShift);
      if (k > 0) {  // sample the segment so the legend avoids lines too
        const cv::Point2d q = ax.Px(rc.thresholds_cm[k - 1], rc.percent[k - 1]);
        for (int s = 1; s < 8; ++s) occupied.push_back(q + (p - q) * (s / 8.0));
      }
    }
    legend.push_back({rc.label, color, LegendKind::kLine});
  }
  DrawLegend(img, ax, legend, occupied);
  return img;
}

Status WriteRecallPlot(const std::string& path, const std::vector<RecallCurve>& curves,
                       const PlotOptions& options) {
  NV_ASSIGN_OR_RETURN(const cv::Mat img, RenderRecallPlot(curves, options));
  return WritePng(path, img);
}

// ---- Boxplots ------------------------------------------------------------------------

BoxStats ComputeBoxStats(const std::vector<double>& samples) {
  BoxStats b;
  b.count = samples.size();
  if (samples.empty()) {
    b.q1 = b.median = b.q3 = b.whisker_low = b.whisker_high = kNaN;
    return b;
  }
  std::vector<double> s = samples;
  std::sort(s.begin(), s.end());
  b.q1 = Quantile(s, 0.25);
  b.median = Quantile(s, 0.5);
  b.q3 = Quantile(s, 0.75);
  const double iqr = b.q3 - b.q1;
  const double lo_fence = b.q1 - 1.5 * iqr, hi_fence = b.q3 + 1.5 * iqr;
  b.whisker_low = b.q1;
  b.whisker_high = b.q3;
  for (double v : s) {
    if (v < lo_fence || v > hi_fence) {
      b.outliers.push_back(v);
    } else {
      b.whisker_low = std::min(b.whisker_low, v);
      b.whisker_high = std::max(b.whisker_high, v);
    }
  }
  return b;
}

BoxplotSeries MakeRpeBoxplotSeries(const EvalReport& report, RpeQuantity quantity,
                                   const std::string& label) {
  BoxplotSeries s;
  s.label = label.empty() ? report.name : label;
  for (const RpeSegment& seg : report.rpe) {
    s.samples.push_back(quantity == RpeQuantity::kTranslationCm ? seg.trans_err_cm
                                                                : seg.rot_err_deg);
  }
  return s;
}

Result<cv::Mat> RenderBoxplot(const std::vector<std::string>& group_labels,
                              const std::vector<BoxplotSeries>& series,
                              const PlotOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  const size_t G = group_labels.size(), M = series.size();
  if (G == 0) return InvalidArgumentError("boxplot: no groups given");
  if (M == 0) return InvalidArgumentError("boxplot: no series given");
  std::vector<std::vector<BoxStats>> stats(M);
  double ymin = std::numeric_limits<double>::infinity(), ymax = -ymin;
  for (size_t m = 0; m < M; ++m) {
    if (series[m].samples.size() != G) {
      return InvalidArgumentError("boxplot: series " + std::to_string(m) + " ('" + series[m].label +
                                  "') has " + std::to_string(series[m].samples.size()) +
                                  " sample sets, expected one per group (" + std::to_string(G) +
                                  ")");
    }
    for (size_t g = 0; g < G; ++g) {
      for (size_t k = 0; k < series[m].samples[g].size(); ++k) {
        if (!std::isfinite(series[m].samples[g][k])) {
          return InvalidArgumentError("boxplot: series " + std::to_string(m) + " ('" +
                                      series[m].label + "') group " + std::to_string(g) +
                                      " sample " + std::to_string(k) + " is not finite");
        }
      }
      stats[m].push_back(ComputeBoxStats(series[m].samples[g]));
      const BoxStats& b = stats[m].back();
      if (b.count == 0) continue;
      ymin = std::min(ymin, b.whisker_low);
      ymax = std::max(ymax, b.whisker_high);
      for (double o : b.outliers) {
        ymin = std::min(ymin, o);
        ymax = std::max(ymax, o);
      }
    }
  }
  if (!std::isfinite(ymax)) ymin = ymax = 0.0;  // every set empty
  ymin = std::min(ymin, 0.0);
  cv::Mat img(options.height_px, options.width_px, CV_8UC3, kWhite);
  DrawTitle(img, options.title.empty() ? "Relative pose error" : options.title, "");
  Axes ax;
  ax.box = cv::Rect(95, 60, options.width_px - 95 - 30, options.height_px - 60 - 75);
  ax.x0 = 0.0;
  ax.x1 = static_cast<double>(G);
  AxisSpec xs, ys;
  for (size_t g = 0; g < G; ++g) xs.ticks.push_back(g + 0.5);
  xs.labels = group_labels;
  const double range = std::max(ymax - ymin, 1e-6) * 1.08;
  ys.step = NiceStep(range, std::max(4, ax.box.height / 70));
  ax.y0 = std::floor(ymin / ys.step + 1e-9) * ys.step;
  ax.y1 = std::ceil((ymin + range) / ys.step - 1e-9) * ys.step;
  if (ax.y1 <= ax.y0) ax.y1 = ax.y0 + ys.step;
  ys.ticks = Ticks(ax.y0, ax.y1, ys.step);
  DrawAxesFrame(img, ax, xs, ys, options.x_label.empty() ? "segment length" : options.x_label,
                options.y_label.empty() ? "error" : options.y_label, /*x_grid=*/false);
  for (size_t g = 1; g < G; ++g) {
    const cv::Point2d p = ax.Px(double(g), ax.y0);
    DashedLine(img, {p.x, double(ax.box.y)}, {p.x, double(ax.box.y + ax.box.height)}, kGrid, 1, 5,
               5);
  }

  std::vector<cv::Point2d> occupied;
  const double slot = 0.8 / M;
  const double half = 0.5 * slot * 0.78;
  for (size_t m = 0; m < M; ++m) {
    const cv::Scalar color = PaletteColor(m);
    for (size_t g = 0; g < G; ++g) {
      const BoxStats& b = stats[m][g];
      const double xc = g + 0.1 + (m + 0.5) * slot;
      if (b.count == 0) {
        const cv::Point2d p = ax.Px(xc, ax.y0 + 0.04 * (ax.y1 - ax.y0));
        Text(img, "n/a", cv::Point(int(p.x), int(p.y)), 0.42, cv::Scalar(130, 130, 130), 1,
             HAlign::kCenter, VAlign::kBottom);
        continue;
      }
      const cv::Point2d tl = ax.Px(xc - half, b.q3), br = ax.Px(xc + half, b.q1);
      const cv::Rect box(cv::Point(int(std::lround(tl.x)), int(std::lround(tl.y))),
                         cv::Point(int(std::lround(br.x)), int(std::lround(br.y)) + 1));
      Line(img, ax.Px(xc, b.q3), ax.Px(xc, b.whisker_high), color, 1);
      Line(img, ax.Px(xc, b.q1), ax.Px(xc, b.whisker_low), color, 1);
      Line(img, ax.Px(xc - half * 0.5, b.whisker_high), ax.Px(xc + half * 0.5, b.whisker_high),
           color, 1);
      Line(img, ax.Px(xc - half * 0.5, b.whisker_low), ax.Px(xc + half * 0.5, b.whisker_low), color,
           1);
      cv::rectangle(img, box, Tint(color, 0.35), cv::FILLED);
      cv::rectangle(img, box, color, 2);
      Line(img, ax.Px(xc - half, b.median), ax.Px(xc + half, b.median), Tint(color, 1.0) * 0.55, 2);
      for (double o : b.outliers) {
        cv::circle(img, ax.Fixed(xc, o), int(2.5 * kSub), color, 1, cv::LINE_AA, kShift);
      }
      for (double y : {b.whisker_low, b.q1, b.median, b.q3, b.whisker_high}) {
        for (double dx : {-half, 0.0, half}) occupied.push_back(ax.Px(xc + dx, y));
      }
      for (double o : b.outliers) occupied.push_back(ax.Px(xc, o));
    }
  }
  std::vector<LegendEntry> legend;
  for (size_t m = 0; m < M; ++m)
    legend.push_back({series[m].label, PaletteColor(m), LegendKind::kBox});
  DrawLegend(img, ax, legend, occupied);
  return img;
}

Status WriteBoxplot(const std::string& path, const std::vector<std::string>& group_labels,
                    const std::vector<BoxplotSeries>& series, const PlotOptions& options) {
  NV_ASSIGN_OR_RETURN(const cv::Mat img, RenderBoxplot(group_labels, series, options));
  return WritePng(path, img);
}

// ---- PNG output ---------------------------------------------------------------------

Status WritePng(const std::string& path, const cv::Mat& img) {
  if (img.empty()) return InvalidArgumentError("cannot write an empty image to '" + path + "'");
  std::vector<uchar> bytes;
  try {
    if (!cv::imencode(".png", img, bytes)) {
      return InternalError("PNG encoding failed for '" + path + "'");
    }
  } catch (const cv::Exception& e) {
    return InternalError("PNG encoding failed for '" + path + "': " + e.what());
  }
  std::ofstream f(path, std::ios::binary);
  if (!f) return InvalidArgumentError("cannot open '" + path + "' for writing the PNG");
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  f.close();
  if (!f) return DataLossError("error while writing the PNG '" + path + "'");
  return Status::Ok();
}

}  // namespace nerfvins::eval
