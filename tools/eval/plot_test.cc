#include "tools/eval/plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "tests/testkit/testkit.h"

namespace nerfvins::eval {
namespace {

std::vector<StampedPose> Circle(size_t n, double radius) {
  std::vector<StampedPose> out;
  for (size_t k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * static_cast<double>(k) / static_cast<double>(n);
    StampedPose p;
    p.t_s = 0.02 * static_cast<double>(k);
    p.T_world_body = SE3d(ExpQuat(Vec3(0, 0, a)),
                          Vec3(radius * std::cos(a), radius * std::sin(a), 0.1 * std::sin(3 * a)));
    out.push_back(p);
  }
  return out;
}

EvalReport MakeReport(double noise_cm, const std::string& name) {
  const std::vector<StampedPose> gt = Circle(1500, 3.0);
  std::vector<StampedPose> est = gt;
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0.0, noise_cm * 0.01);
  for (StampedPose& p : est)
    p.T_world_body.set_p(p.T_world_body.p() + Vec3(g(rng), g(rng), g(rng)));
  EvalOptions o;
  o.name = name;
  const auto r = EvaluateTrajectories(est, gt, o);
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return *r;
}

// Pixels that are not (near) white, and pixels close to a BGR colour.
int InkPixels(const cv::Mat& img) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      n += (p[0] < 240 || p[1] < 240 || p[2] < 240) ? 1 : 0;
    }
  return n;
}
int PixelsNear(const cv::Mat& img, const cv::Vec3b& c, int tol = 30) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      n += (std::abs(p[0] - c[0]) + std::abs(p[1] - c[1]) + std::abs(p[2] - c[2]) < tol) ? 1 : 0;
    }
  return n;
}

TEST(EvalPlot, TrajectoryPlotIsDrawnAndWritten) {
  const EvalReport r = MakeReport(2.0, "noisy");
  const auto img = RenderTrajectoryPlot(r);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  EXPECT_EQ(img->cols, 1100);
  EXPECT_EQ(img->rows, 1200);
  EXPECT_EQ(img->type(), CV_8UC3);
  // White background with a modest amount of ink.
  const int ink = InkPixels(*img);
  EXPECT_GT(ink, 10000);
  EXPECT_LT(ink, img->cols * img->rows / 3);
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(180, 119, 31)), 500);  // the estimate (blue)
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(40, 39, 214)), 300);   // the error curve (red)
  EXPECT_EQ(img->at<cv::Vec3b>(3, 3), cv::Vec3b(255, 255, 255));

  const std::string dir = testkit::MakeTempDir("plot");
  const std::string path = dir + "/trajectory.png";
  ASSERT_TRUE(WriteTrajectoryPlot(path, r).ok());
  const cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(back.empty());
  EXPECT_EQ(cv::norm(back, *img, cv::NORM_INF), 0.0);  // PNG is lossless

  TrajectoryPlotOptions small;
  small.width_px = 100;
  EXPECT_FALSE(RenderTrajectoryPlot(r, small).ok());
  EXPECT_FALSE(RenderTrajectoryPlot(EvalReport(), {}).ok());
  const Status bad = WriteTrajectoryPlot(dir + "/no/such/dir/x.png", r);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("no/such/dir/x.png"), std::string::npos);
}

TEST(EvalPlot, BoxStatsFollowTukey) {
  const BoxStats b = ComputeBoxStats({9, 1, 2, 3, 4, 5, 6, 7, 8, 100});
  EXPECT_EQ(b.count, 10u);
  EXPECT_DOUBLE_EQ(b.q1, 3.25);
  EXPECT_DOUBLE_EQ(b.median, 5.5);
  EXPECT_DOUBLE_EQ(b.q3, 7.75);
  EXPECT_DOUBLE_EQ(b.whisker_low, 1.0);
  EXPECT_DOUBLE_EQ(b.whisker_high, 9.0);
  ASSERT_EQ(b.outliers.size(), 1u);
  EXPECT_EQ(b.outliers[0], 100.0);
  const BoxStats one = ComputeBoxStats({2.0});
  EXPECT_EQ(one.median, 2.0);
  EXPECT_EQ(one.whisker_low, 2.0);
  EXPECT_EQ(one.whisker_high, 2.0);
  EXPECT_EQ(ComputeBoxStats({}).count, 0u);
  EXPECT_TRUE(std::isnan(ComputeBoxStats({}).median));
}

TEST(EvalPlot, RecallCurvesForSeveralMethods) {
  const EvalReport a = MakeReport(1.0, "method A");
  const EvalReport b = MakeReport(4.0, "method B");
  std::vector<double> thresholds;
  for (int k = 0; k <= 40; ++k) thresholds.push_back(0.5 * k);
  const RecallCurve ca = MakeRecallCurve(a, thresholds);
  const RecallCurve cb = MakeRecallCurve(b, thresholds, "B (relabelled)");
  EXPECT_EQ(ca.label, "method A");
  EXPECT_EQ(cb.label, "B (relabelled)");
  ASSERT_EQ(ca.percent.size(), thresholds.size());
  EXPECT_EQ(ca.percent.front(), 0.0);
  EXPECT_EQ(ca.percent.back(), 100.0);
  for (size_t k = 1; k < thresholds.size(); ++k) {
    EXPECT_GE(ca.percent[k], ca.percent[k - 1]);
    EXPECT_GE(ca.percent[k], cb.percent[k]);  // less noise: higher recall
  }
  PlotOptions o;
  o.title = "Recall";
  const auto img = RenderRecallPlot({ca, cb}, o);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(180, 119, 31)), 300);
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(14, 127, 255)), 300);
  const std::string path = testkit::MakeTempDir("recall") + "/recall.png";
  ASSERT_TRUE(WriteRecallPlot(path, {ca, cb}, o).ok());
  EXPECT_FALSE(cv::imread(path).empty());

  RecallCurve bad = ca;
  std::swap(bad.thresholds_cm[1], bad.thresholds_cm[2]);
  const auto e = RenderRecallPlot({ca, bad});
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.status().message().find("curve 1"), std::string::npos);
  EXPECT_FALSE(RenderRecallPlot({}).ok());
}

TEST(EvalPlot, RpeBoxplotsForSeveralMethods) {
  const EvalReport a = MakeReport(1.0, "method A");
  const EvalReport b = MakeReport(4.0, "method B");
  const BoxplotSeries sa = MakeRpeBoxplotSeries(a, RpeQuantity::kTranslationCm);
  const BoxplotSeries sb = MakeRpeBoxplotSeries(b, RpeQuantity::kTranslationCm);
  ASSERT_EQ(sa.samples.size(), a.rpe.size());
  EXPECT_EQ(sa.samples[0], a.rpe[0].trans_err_cm);
  EXPECT_EQ(MakeRpeBoxplotSeries(a, RpeQuantity::kRotationDeg).samples[1], a.rpe[1].rot_err_deg);
  const std::vector<std::string> groups = {"1 m", "2 m", "4 m", "8 m", "16 m"};
  PlotOptions o;
  o.title = "RPE translation";
  o.y_label = "translation error [cm]";
  const auto img = RenderBoxplot(groups, {sa, sb}, o);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(180, 119, 31)), 200);
  EXPECT_GT(PixelsNear(*img, cv::Vec3b(14, 127, 255)), 200);
  const std::string path = testkit::MakeTempDir("box") + "/box.png";
  ASSERT_TRUE(WriteBoxplot(path, groups, {sa, sb}, o).ok());
  EXPECT_FALSE(cv::imread(path).empty());

  // An empty group (segment longer than the run) is drawn as n/a, not an error.
  BoxplotSeries with_empty = sa;
  with_empty.samples[4].clear();
  EXPECT_TRUE(RenderBoxplot(groups, {with_empty, sb}, o).ok());
  const auto mismatch = RenderBoxplot({"1 m"}, {sa});
  ASSERT_FALSE(mismatch.ok());
  EXPECT_NE(mismatch.status().message().find("expected one per group"), std::string::npos);
  BoxplotSeries nan = sa;
  nan.samples[0][0] = NAN;
  EXPECT_FALSE(RenderBoxplot(groups, {nan}, o).ok());
}

}  // namespace
}  // namespace nerfvins::eval
