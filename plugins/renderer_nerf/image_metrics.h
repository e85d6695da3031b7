// Image quality metrics for held-out evaluation.
//
// PSNR = -10 log10(MSE) over all pixels and the three channels, values in [0, 1].
// SSIM (Wang, Bovik, Sheikh, Simoncelli 2004, eq. 13) with the standard
// 11x11 Gaussian window (sigma 1.5), K1 = 0.01, K2 = 0.03, dynamic range 1;
// computed per RGB channel and averaged over the channels, over the pixels
// whose whole window lies inside the image ("valid" region).
#pragma once

#include <opencv2/core.hpp>

namespace nerfvins::nerf {

/// a, b: CV_32FC3 (or CV_32FC1) of the same size with values in [0, 1].
double Psnr(const cv::Mat& a, const cv::Mat& b);
double Ssim(const cv::Mat& a, const cv::Mat& b);

}  // namespace nerfvins::nerf
