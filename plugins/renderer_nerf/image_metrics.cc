#include "plugins/renderer_nerf/image_metrics.h"

#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace nerfvins::nerf {

double Psnr(const cv::Mat& a, const cv::Mat& b) {
  CV_Assert(a.size() == b.size() && a.type() == b.type());
  cv::Mat diff;
  cv::subtract(a, b, diff);
  diff = diff.mul(diff);
  const cv::Scalar s = cv::sum(diff);
  const double mse = (s[0] + s[1] + s[2] + s[3]) / (static_cast<double>(a.total()) * a.channels());
  if (mse <= 0.0) return std::numeric_limits<double>::infinity();
  return -10.0 * std::log10(mse);
}

double Ssim(const cv::Mat& a, const cv::Mat& b) {
  CV_Assert(a.size() == b.size() && a.type() == b.type());
  constexpr int kWin = 11;
  constexpr double kSigma = 1.5;
  constexpr double C1 = 0.01 * 0.01, C2 = 0.03 * 0.03;
  const int r = kWin / 2;
  if (a.cols < kWin || a.rows < kWin) return std::numeric_limits<double>::quiet_NaN();
  std::vector<cv::Mat> ca, cb;
  cv::split(a, ca);
  cv::split(b, cb);
  const cv::Rect valid(r, r, a.cols - 2 * r, a.rows - 2 * r);
  double total = 0.0;
  for (size_t c = 0; c < ca.size(); ++c) {
    cv::Mat x, y;
    ca[c].convertTo(x, CV_64F);
    cb[c].convertTo(y, CV_64F);
    auto blur = [&](const cv::Mat& m) {
      cv::Mat o;
      cv::GaussianBlur(m, o, cv::Size(kWin, kWin), kSigma, kSigma, cv::BORDER_REFLECT);
      return o;
    };
    const cv::Mat mx = blur(x), my = blur(y);
    const cv::Mat sxx = blur(x.mul(x)) - mx.mul(mx);
    const cv::Mat syy = blur(y.mul(y)) - my.mul(my);
    const cv::Mat sxy = blur(x.mul(y)) - mx.mul(my);
    const cv::Mat num = (2 * mx.mul(my) + C1).mul(2 * sxy + C2);
    const cv::Mat den = (mx.mul(mx) + my.mul(my) + C1).mul(sxx + syy + C2);
    cv::Mat map;
    cv::divide(num, den, map);
    total += cv::mean(map(valid))[0];
  }
  return total / static_cast<double>(ca.size());
}

}  // namespace nerfvins::nerf
