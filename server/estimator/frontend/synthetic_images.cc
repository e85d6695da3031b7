#include "server/estimator/frontend/synthetic_images.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace nerfvins::frontend_testing {

cv::Mat MakeTexture(int width, int height, uint64_t seed, int num_shapes) {
  cv::RNG rng(seed);
  cv::Mat coarse(std::max(1, height / 4), std::max(1, width / 4), CV_8UC1);
  rng.fill(coarse, cv::RNG::UNIFORM, 0, 256);
  cv::Mat texture;
  cv::resize(coarse, texture, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  for (int i = 0; i < num_shapes; ++i) {
    const cv::Scalar grey(rng.uniform(0, 256));
    const cv::Point c(rng.uniform(0, width), rng.uniform(0, height));
    const int r = rng.uniform(4, 22);
    switch (rng.uniform(0, 3)) {
      case 0:
        cv::rectangle(texture, cv::Rect(c.x - r, c.y - r / 2, 2 * r, r + rng.uniform(2, 2 * r)),
                      grey, cv::FILLED);
        break;
      case 1:
        cv::circle(texture, c, r, grey, cv::FILLED, cv::LINE_AA);
        break;
      default: {
        std::vector<cv::Point> tri = {
            c, c + cv::Point(rng.uniform(-2 * r, 2 * r), rng.uniform(-2 * r, 2 * r)),
            c + cv::Point(rng.uniform(-2 * r, 2 * r), rng.uniform(-2 * r, 2 * r))};
        cv::fillConvexPoly(texture, tri, grey, cv::LINE_AA);
        break;
      }
    }
  }
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 0.8);
  return texture;
}

cv::Mat WarpView(const cv::Mat& texture, const cv::Matx33d& H_k_0, const cv::Point2d& offset,
                 const cv::Size& size) {
  // Map from frame pixels to texture pixels: M = T(offset) H_k_0^-1.
  const cv::Matx33d T(1, 0, offset.x, 0, 1, offset.y, 0, 0, 1);
  const cv::Matx33d M = T * H_k_0.inv();
  cv::Mat frame;
  cv::warpPerspective(texture, frame, M, size, cv::INTER_CUBIC | cv::WARP_INVERSE_MAP,
                      cv::BORDER_REFLECT_101);
  return frame;
}

cv::Matx33d SimilarityAbout(const cv::Point2d& c, double angle_rad, double scale,
                            const cv::Point2d& t) {
  const double cs = std::cos(angle_rad) * scale;
  const double sn = std::sin(angle_rad) * scale;
  const cv::Matx33d to_origin(1, 0, -c.x, 0, 1, -c.y, 0, 0, 1);
  const cv::Matx33d rs(cs, -sn, 0, sn, cs, 0, 0, 0, 1);
  const cv::Matx33d back(1, 0, c.x + t.x, 0, 1, c.y + t.y, 0, 0, 1);
  return back * rs * to_origin;
}

cv::Point2d Apply(const cv::Matx33d& H, const cv::Point2d& p) {
  const cv::Vec3d q = H * cv::Vec3d(p.x, p.y, 1.0);
  return cv::Point2d(q[0] / q[2], q[1] / q[2]);
}

}  // namespace nerfvins::frontend_testing
