#include "plugins/descriptor_xfeat/xfeat_decode.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

namespace nerfvins::xfeat {
namespace {

TEST(Letterbox, ScalesIntoTheTopLeftKeepingAspect) {
  const Letterbox lb = ComputeLetterbox(752, 480, 640);
  EXPECT_EQ(lb.content_width, 640);
  EXPECT_EQ(lb.content_height, 409);  // round(480 * 640 / 752) = round(408.5)
  EXPECT_DOUBLE_EQ(lb.scale_x, 640.0 / 752.0);
  EXPECT_DOUBLE_EQ(lb.scale_y, 409.0 / 480.0);
  const Letterbox small = ComputeLetterbox(424, 240, 640);
  EXPECT_EQ(small.content_width, 640);
  EXPECT_EQ(small.content_height, 362);
  const Letterbox tall = ComputeLetterbox(100, 1000, 640);
  EXPECT_EQ(tall.content_width, 64);
  EXPECT_EQ(tall.content_height, 640);
  // Pixel-centre mapping: the image's corners map to the content's corners.
  for (const Letterbox& l : {lb, small, tall}) {
    const cv::Point2d c0 = l.ToInput({-0.5, -0.5});
    const cv::Point2d c1 = l.ToInput({l.image_width - 0.5, l.image_height - 0.5});
    EXPECT_NEAR(c0.x, -0.5, 1e-12);
    EXPECT_NEAR(c0.y, -0.5, 1e-12);
    EXPECT_NEAR(c1.x, l.content_width - 0.5, 1e-9);
    EXPECT_NEAR(c1.y, l.content_height - 0.5, 1e-9);
    const cv::Point2d p(123.25, 77.5);
    const cv::Point2d back = l.ToImage(l.ToInput(p));
    EXPECT_NEAR(back.x, p.x, 1e-9);
    EXPECT_NEAR(back.y, p.y, 1e-9);
  }
  EXPECT_TRUE(lb.InContent(639, 408));
  EXPECT_FALSE(lb.InContent(639, 409));
  EXPECT_FALSE(lb.InContent(-1, 0));
}

TEST(Letterbox, ImageContentAndPadding) {
  cv::Mat gray(240, 424, CV_8UC1);
  cv::randu(gray, 0, 256);
  const Letterbox lb = ComputeLetterbox(424, 240, 640);
  const cv::Mat in = LetterboxImage(gray, lb, Padding::kReflect);
  ASSERT_EQ(in.rows, 640);
  ASSERT_EQ(in.cols, 640);
  ASSERT_EQ(in.type(), CV_32FC1);
  cv::Mat resized, expect;
  cv::resize(gray, resized, cv::Size(640, 362), 0, 0, cv::INTER_LINEAR);
  resized.convertTo(expect, CV_32F, 1.0 / 255.0);
  EXPECT_LT(cv::norm(in(cv::Rect(0, 0, 640, 362)), expect, cv::NORM_INF), 1e-6);
  // Reflect-101: row 362 + k mirrors row 360 - k.
  for (int k = 0; k < 100; ++k)
    EXPECT_EQ(cv::norm(in.row(362 + k), in.row(360 - k), cv::NORM_INF), 0.0) << k;
  const cv::Mat mean_pad = LetterboxImage(gray, lb, Padding::kConstant);
  const double m = cv::mean(expect)[0];
  EXPECT_NEAR(mean_pad.at<float>(500, 17), m, 1e-6);
  EXPECT_NEAR(mean_pad.at<float>(639, 639), m, 1e-6);

  // Padding wider than the content: mirrored repeatedly, values stay in [0, 1].
  cv::Mat wide(50, 2000, CV_8UC1);
  cv::randu(wide, 0, 256);
  const Letterbox lw = ComputeLetterbox(2000, 50, 640);
  EXPECT_EQ(lw.content_height, 16);
  const cv::Mat iw = LetterboxImage(wide, lw, Padding::kReflect);
  double lo, hi;
  cv::minMaxLoc(iw, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
  // Period 2 * 16 - 2 = 30 rows: row 30 equals row 0, row 16 equals row 14.
  EXPECT_EQ(cv::norm(iw.row(30), iw.row(0), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(iw.row(16), iw.row(14), cv::NORM_INF), 0.0);
}

/// Logits for a G x G grid: all zero except the given (cell, channel) set high.
std::vector<float> Logits(int G, const std::vector<std::array<int, 3>>& hot, float value) {
  std::vector<float> l(static_cast<size_t>(65) * G * G, 0.0f);
  for (const auto& [cx, cy, c] : hot) l[static_cast<size_t>(c) * G * G + cy * G + cx] = value;
  return l;
}

TEST(DecodeHeatmap, SoftmaxDropsTheDustbinAndPlacesChannelsRowMajor) {
  const int G = 4;
  // Cell (1, 2), channel 8 * 3 + 5 -> input pixel (8 + 5, 16 + 3).
  const std::vector<float> l = Logits(G, {{1, 2, 29}, {3, 0, 64}}, 10.0f);
  const cv::Mat heat = DecodeHeatmap(l.data(), G, G);
  ASSERT_EQ(heat.rows, 32);
  ASSERT_EQ(heat.cols, 32);
  const float p_hot = std::exp(10.0f) / (std::exp(10.0f) + 64.0f);
  const float p_cold = 1.0f / (std::exp(10.0f) + 64.0f);
  EXPECT_NEAR(heat.at<float>(19, 13), p_hot, 1e-6);
  EXPECT_NEAR(heat.at<float>(16, 8), p_cold, 1e-7);
  // The dustbin cell (3, 0): every position ~ 1 / (e^10 + 64).
  for (int dy = 0; dy < 8; ++dy)
    for (int dx = 0; dx < 8; ++dx) EXPECT_NEAR(heat.at<float>(dy, 24 + dx), p_cold, 1e-7);
  // An all-zero cell: uniform 1 / 65.
  EXPECT_NEAR(heat.at<float>(0, 0), 1.0f / 65.0f, 1e-7);
  // Per cell the 64 positions sum to 1 - p(dustbin).
  double s = 0;
  for (int dy = 0; dy < 8; ++dy)
    for (int dx = 0; dx < 8; ++dx) s += heat.at<float>(16 + dy, 8 + dx);
  EXPECT_NEAR(s, 1.0 - p_cold, 1e-5);
  // Large logits do not overflow.
  const std::vector<float> big = Logits(G, {{0, 0, 0}}, 1000.0f);
  const cv::Mat hb = DecodeHeatmap(big.data(), G, G);
  EXPECT_NEAR(hb.at<float>(0, 0), 1.0f, 1e-6);
  EXPECT_TRUE(std::isfinite(hb.at<float>(0, 1)));
}

TEST(FindPeaks, LocalMaximaAboveThresholdInsideTheValidRegion) {
  cv::Mat heat(40, 40, CV_32FC1, cv::Scalar(0.01f));
  heat.at<float>(10, 10) = 0.5f;
  heat.at<float>(10, 12) = 0.4f;   // within radius 2 of a stronger peak: suppressed
  heat.at<float>(10, 15) = 0.3f;   // 5 px away: a peak of its own
  heat.at<float>(30, 30) = 0.04f;  // below the threshold
  heat.at<float>(5, 35) = 0.9f;    // outside the valid width 30
  heat.at<float>(20, 29) = 0.2f;   // at the valid edge
  heat.at<float>(20, 31) = 0.95f;  // beyond the edge: must not suppress (20, 29)
  const std::vector<Peak> p = FindPeaks(heat, 2, 0.05f, 30, 40);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].x, 10);
  EXPECT_EQ(p[0].y, 10);
  EXPECT_EQ(p[1].x, 15);
  EXPECT_EQ(p[2].x, 29);
  EXPECT_EQ(p[2].y, 20);
  EXPECT_FLOAT_EQ(p[2].heat, 0.2f);
  const std::vector<Peak> r0 = FindPeaks(heat, 0, 0.05f, 40, 40);
  EXPECT_EQ(r0.size(), 6u) << "radius 0: every pixel above the threshold";
  EXPECT_TRUE(FindPeaks(heat, 2, 0.05f, 0, 40).empty());
}

TEST(SampleBilinear, ExactOnLinearMapsAndClampedAtTheBorder) {
  const int G = 6, C = 3;
  std::vector<float> map(static_cast<size_t>(C) * G * G);
  for (int c = 0; c < C; ++c)
    for (int y = 0; y < G; ++y)
      for (int x = 0; x < G; ++x) map[(c * G + y) * G + x] = 1.0f + c + 0.5f * x - 0.25f * y;
  float out[C];
  SampleBilinear(map.data(), C, G, G, 2.3, 4.6, out);
  for (int c = 0; c < C; ++c) EXPECT_NEAR(out[c], 1.0 + c + 0.5 * 2.3 - 0.25 * 4.6, 1e-5);
  SampleBilinear(map.data(), C, G, G, -3.0, 99.0, out);  // clamped to (0, 5)
  for (int c = 0; c < C; ++c) EXPECT_NEAR(out[c], 1.0 + c - 0.25 * 5, 1e-6);
  SampleBilinear(map.data(), C, G, G, 5.0, 5.0, out);  // last cell exactly
  EXPECT_NEAR(out[0], 1.0 + 2.5 - 1.25, 1e-6);
}

TEST(InputToGrid, CellCentres) {
  EXPECT_DOUBLE_EQ(InputToGrid(3.5), 0.0);   // centre of cell 0 (pixels 0..7)
  EXPECT_DOUBLE_EQ(InputToGrid(11.5), 1.0);  // centre of cell 1
  EXPECT_DOUBLE_EQ(InputToGrid(0.0), -0.4375);
}

TEST(KeepTopK, ByScoreThenPosition) {
  std::vector<Peak> p = {{5, 5, 0.f, 0.2f},
                         {1, 9, 0.f, 0.9f},
                         {0, 9, 0.f, 0.9f},
                         {7, 1, 0.f, 0.9f},
                         {3, 3, 0.f, 0.1f}};
  KeepTopK(&p, 3);
  ASSERT_EQ(p.size(), 3u);
  EXPECT_EQ(p[0].y, 1);
  EXPECT_EQ(p[1].x, 0);
  EXPECT_EQ(p[2].x, 1);
}

}  // namespace
}  // namespace nerfvins::xfeat
