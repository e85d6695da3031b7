#include "server/plugin_host/conversions.h"

#include <gtest/gtest.h>

namespace nerfvins {
namespace {

TEST(Conversions, ImageViews) {
  cv::Mat gray(10, 20, CV_8UC1, cv::Scalar(7));
  Result<nv_image> g = ToNvImageView(gray);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->width, 20);
  EXPECT_EQ(g->height, 10);
  EXPECT_EQ(g->stride, 20);
  EXPECT_EQ(g->format, NV_PIXEL_GRAY8);
  EXPECT_EQ(g->data, gray.data);
  // A ROI keeps the parent's stride.
  cv::Mat big(30, 40, CV_8UC3);
  Result<nv_image> roi = ToNvImageView(big(cv::Rect(5, 5, 10, 10)));
  ASSERT_TRUE(roi.ok());
  EXPECT_EQ(roi->stride, 120);
  EXPECT_EQ(roi->format, NV_PIXEL_RGB8);
  Result<nv_image> f = ToNvImageView(cv::Mat(4, 4, CV_32FC1), "mask");
  ASSERT_FALSE(f.ok());
  EXPECT_NE(f.status().message().find("mask must be CV_8UC1"), std::string::npos);
  EXPECT_FALSE(ToNvImageView(cv::Mat()).ok());
}

}  // namespace
}  // namespace nerfvins
