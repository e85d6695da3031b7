#include "server/plugin_host/conversions.h"

#include <gtest/gtest.h>

#include <limits>

namespace nerfvins {
namespace {

TEST(Conversions, CameraRoundTrip) {
  for (DistortionModel model :
       {DistortionModel::kNone, DistortionModel::kRadtan, DistortionModel::kEquidistant}) {
    const Vec4 d = model == DistortionModel::kNone ? Vec4::Zero() : Vec4(0.1, -0.02, 0.003, 0.0004);
    Result<Camera> created = Camera::Create(640, 480, 500.5, 501.25, 319.75, 240.5, model, d);
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    const Camera cam = *created;
    const nv_camera c = ToNvCamera(cam);
    EXPECT_EQ(c.width, 640);
    EXPECT_EQ(c.height, 480);
    EXPECT_EQ(c.distortion_model, static_cast<int>(model));
    Result<Camera> back = FromNvCamera(c);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->params(), cam.params());
    EXPECT_EQ(back->model(), model);
  }
}

TEST(Conversions, InvalidCamerasAreRejectedWithTheFieldName) {
  const nv_camera ok =
      ToNvCamera(*Camera::Create(64, 48, 50, 50, 32, 24, DistortionModel::kNone, Vec4::Zero()));
  nv_camera c = ok;
  c.distortion_model = 5;
  Result<Camera> r = FromNvCamera(c, "render camera");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("render camera.distortion_model 5"), std::string::npos)
      << r.status().message();
  c = ok;
  c.fx = -1;
  EXPECT_FALSE(FromNvCamera(c).ok());
  c = ok;
  c.width = 0;
  EXPECT_FALSE(FromNvCamera(c).ok());
}

TEST(Conversions, PoseRoundTripAndValidation) {
  const SE3d T(ExpQuat(Vec3(0.3, -0.2, 0.9)), Vec3(1, -2, 3));
  const nv_pose p = ToNvPose(T);
  EXPECT_DOUBLE_EQ(p.qw, T.q().w());
  EXPECT_DOUBLE_EQ(p.tz, 3.0);
  Result<SE3d> back = FromNvPose(p);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->isApprox(T, 1e-12));
  nv_pose bad = p;
  bad.qw *= 1.1;
  EXPECT_FALSE(FromNvPose(bad).ok());
  bad = p;
  bad.tx = std::numeric_limits<double>::infinity();
  Result<SE3d> r = FromNvPose(bad, "T_map_rendered");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("T_map_rendered has a non-finite value"), std::string::npos);
}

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

TEST(Conversions, StatusCodes) {
  EXPECT_EQ(FromNvStatus(NV_OK), StatusCode::kOk);
  EXPECT_EQ(FromNvStatus(NV_ERR_CANCELLED), StatusCode::kCancelled);
  EXPECT_EQ(FromNvStatus(NV_ERR_NOT_FOUND), StatusCode::kNotFound);
  EXPECT_EQ(FromNvStatus(NV_ERR_DATA_LOSS), StatusCode::kDataLoss);
  EXPECT_EQ(FromNvStatus(99), StatusCode::kUnknown);
  EXPECT_EQ(FromNvStatus(-3), StatusCode::kUnknown);
}

}  // namespace
}  // namespace nerfvins
