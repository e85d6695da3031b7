#include "plugins/renderer_nerf/image_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace nerfvins::nerf {
namespace {

cv::Mat Pattern(int w, int h) {
  cv::Mat m(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      m.at<cv::Vec3f>(y, x) =
          cv::Vec3f(0.5f + 0.4f * std::sin(0.3f * x), 0.5f + 0.4f * std::cos(0.2f * y),
                    ((x / 4 + y / 4) % 2) ? 0.8f : 0.2f);
  return m;
}

TEST(ImageMetrics, PsnrOfKnownError) {
  const cv::Mat a = Pattern(40, 30);
  cv::Mat b = a + cv::Scalar(0.1, 0.1, 0.1);
  EXPECT_NEAR(Psnr(a, b), 20.0, 1e-4);  // MSE 0.01
  EXPECT_TRUE(std::isinf(Psnr(a, a)));
}

TEST(ImageMetrics, SsimIdentityAndDegradation) {
  const cv::Mat a = Pattern(48, 36);
  EXPECT_NEAR(Ssim(a, a), 1.0, 1e-9);
  cv::Mat blurred, noisy = a.clone();
  cv::GaussianBlur(a, blurred, cv::Size(7, 7), 2.0);
  cv::randn(noisy, cv::Scalar::all(0), cv::Scalar::all(0.2));
  noisy += a;
  const double s_blur = Ssim(a, blurred), s_noise = Ssim(a, noisy);
  EXPECT_LT(s_blur, 0.95);
  EXPECT_GT(s_blur, 0.2);
  EXPECT_LT(s_noise, s_blur);
  // Symmetric.
  EXPECT_NEAR(Ssim(a, blurred), Ssim(blurred, a), 1e-12);
  // A constant shift of the mean only changes the luminance term:
  // l = (2 mu_x mu_y + C1) / (mu_x^2 + mu_y^2 + C1) on flat images.
  const cv::Mat flat(20, 20, CV_32FC3, cv::Scalar::all(0.5)),
      flat2(20, 20, CV_32FC3, cv::Scalar::all(0.6));
  const double C1 = 1e-4;
  EXPECT_NEAR(Ssim(flat, flat2), (2 * 0.5 * 0.6 + C1) / (0.25 + 0.36 + C1), 1e-6);
}

}  // namespace
}  // namespace nerfvins::nerf
