// Seeded synthetic images for the front-end tests and benchmarks: a random
// texture (smooth noise + sharp random shapes) and views of it warped by
// known homographies, so the true position of every pixel in every frame is
// known exactly.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace nerfvins::frontend_testing {

/// A CV_8UC1 texture of the given size: uniform noise at 1/4 resolution
/// upsampled (smooth blobs), plus `num_shapes` filled rectangles, circles and
/// triangles of random grey levels (corners), band-limited by a Gaussian of
/// sigma 0.8 px. Deterministic for a seed.
cv::Mat MakeTexture(int width, int height, uint64_t seed, int num_shapes = 150);

/// A view of `texture`: frame(x) = texture(offset + H_k_0^-1 x) (bicubic),
/// i.e. the texture pixel seen at x_0 in the reference view (offset,
/// identity) is at x_k = H_k_0 x_0 in this one. Pixel centres at integers.
cv::Mat WarpView(const cv::Mat& texture, const cv::Matx33d& H_k_0, const cv::Point2d& offset,
                 const cv::Size& size);

/// H = T(c + t) R(angle) S(scale) T(-c): rotation by `angle_rad` and scaling
/// about centre c, then a translation t (pixels).
cv::Matx33d SimilarityAbout(const cv::Point2d& c, double angle_rad, double scale,
                            const cv::Point2d& t);

/// Applies a homography to a point.
cv::Point2d Apply(const cv::Matx33d& H, const cv::Point2d& p);

}  // namespace nerfvins::frontend_testing
