#include "plugins/descriptor_xfeat/xfeat_decode.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace nerfvins::xfeat {

cv::Point2d Letterbox::ToInput(const cv::Point2d& p) const {
  return {scale_x * (p.x + 0.5) - 0.5, scale_y * (p.y + 0.5) - 0.5};
}

cv::Point2d Letterbox::ToImage(const cv::Point2d& p) const {
  return {(p.x + 0.5) / scale_x - 0.5, (p.y + 0.5) / scale_y - 0.5};
}

Letterbox ComputeLetterbox(int width, int height, int input_size) {
  Letterbox lb;
  lb.input_size = input_size;
  lb.image_width = width;
  lb.image_height = height;
  const double s =
      std::min(static_cast<double>(input_size) / width, static_cast<double>(input_size) / height);
  lb.content_width = std::clamp(static_cast<int>(std::lround(s * width)), 1, input_size);
  lb.content_height = std::clamp(static_cast<int>(std::lround(s * height)), 1, input_size);
  lb.scale_x = static_cast<double>(lb.content_width) / width;
  lb.scale_y = static_cast<double>(lb.content_height) / height;
  return lb;
}

cv::Mat LetterboxImage(const cv::Mat& gray, const Letterbox& lb, Padding padding) {
  CV_Assert(gray.type() == CV_8UC1 && gray.cols == lb.image_width && gray.rows == lb.image_height);
  cv::Mat content;
  const bool shrink = lb.content_width < gray.cols || lb.content_height < gray.rows;
  if (lb.content_width == gray.cols && lb.content_height == gray.rows) {
    content = gray;
  } else {
    cv::resize(gray, content, cv::Size(lb.content_width, lb.content_height), 0, 0,
               shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  cv::Mat content_f;
  content.convertTo(content_f, CV_32F, 1.0 / 255.0);
  const int right = lb.input_size - lb.content_width;
  const int bottom = lb.input_size - lb.content_height;
  cv::Mat out;
  if (padding == Padding::kReflect && lb.content_width > 1 && lb.content_height > 1 &&
      right < lb.content_width && bottom < lb.content_height) {
    cv::copyMakeBorder(content_f, out, 0, bottom, 0, right, cv::BORDER_REFLECT_101);
  } else if (padding == Padding::kReflect && lb.content_width > 1 && lb.content_height > 1) {
    // Padding wider than the content: reflect repeatedly (OpenCV's border
    // modes mirror once), i.e. tile mirrored copies.
    out.create(lb.input_size, lb.input_size, CV_32F);
    const int w = lb.content_width, h = lb.content_height;
    auto mirror = [](int i, int n) {
      const int period = 2 * n - 2;
      int k = i % period;
      return k < n ? k : period - k;
    };
    for (int y = 0; y < lb.input_size; ++y) {
      const float* src = content_f.ptr<float>(mirror(y, h));
      float* dst = out.ptr<float>(y);
      for (int x = 0; x < lb.input_size; ++x) dst[x] = src[mirror(x, w)];
    }
  } else {
    const double mean = cv::mean(content_f)[0];
    cv::copyMakeBorder(content_f, out, 0, bottom, 0, right, cv::BORDER_CONSTANT, cv::Scalar(mean));
  }
  return out;
}

cv::Mat DecodeHeatmap(const float* logits, int gh, int gw) {
  cv::Mat heat(8 * gh, 8 * gw, CV_32FC1);
  const size_t plane = static_cast<size_t>(gh) * gw;
  float e[65];
  for (int cy = 0; cy < gh; ++cy) {
    for (int cx = 0; cx < gw; ++cx) {
      const size_t cell = static_cast<size_t>(cy) * gw + cx;
      float mx = -std::numeric_limits<float>::infinity();
      for (int c = 0; c < 65; ++c) mx = std::max(mx, logits[c * plane + cell]);
      float sum = 0.0f;
      for (int c = 0; c < 65; ++c) {
        e[c] = std::exp(logits[c * plane + cell] - mx);
        sum += e[c];
      }
      const float inv = 1.0f / sum;
      for (int dy = 0; dy < 8; ++dy) {
        float* row = heat.ptr<float>(8 * cy + dy) + 8 * cx;
        for (int dx = 0; dx < 8; ++dx) row[dx] = e[8 * dy + dx] * inv;
      }
    }
  }
  return heat;
}

std::vector<Peak> FindPeaks(const cv::Mat& heat_in, int radius, float threshold, int valid_width,
                            int valid_height) {
  CV_Assert(heat_in.type() == CV_32FC1);
  valid_width = std::clamp(valid_width, 0, heat_in.cols);
  valid_height = std::clamp(valid_height, 0, heat_in.rows);
  std::vector<Peak> peaks;
  if (valid_width == 0 || valid_height == 0) return peaks;
  // Outside the valid region counts as 0: crop (a copy: OpenCV filters on a
  // view read the parent's pixels beyond the view), then dilate with a zero
  // border.
  const cv::Mat heat = heat_in(cv::Rect(0, 0, valid_width, valid_height)).clone();
  cv::Mat window_max;
  if (radius > 0) {
    cv::dilate(heat, window_max,
               cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * radius + 1, 2 * radius + 1)),
               cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  } else {
    window_max = heat;
  }
  for (int y = 0; y < valid_height; ++y) {
    const float* h = heat.ptr<float>(y);
    const float* m = window_max.ptr<float>(y);
    for (int x = 0; x < valid_width; ++x)
      if (h[x] > threshold && h[x] >= m[x]) peaks.push_back({x, y, h[x], h[x]});
  }
  return peaks;
}

void SampleBilinear(const float* map, int channels, int gh, int gw, double gx, double gy,
                    float* out) {
  gx = std::clamp(gx, 0.0, static_cast<double>(gw - 1));
  gy = std::clamp(gy, 0.0, static_cast<double>(gh - 1));
  const int x0 = std::min(static_cast<int>(gx), gw - 1),
            y0 = std::min(static_cast<int>(gy), gh - 1);
  const int x1 = std::min(x0 + 1, gw - 1), y1 = std::min(y0 + 1, gh - 1);
  const float ax = static_cast<float>(gx - x0), ay = static_cast<float>(gy - y0);
  const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
  const size_t plane = static_cast<size_t>(gh) * gw;
  const size_t i00 = static_cast<size_t>(y0) * gw + x0, i01 = static_cast<size_t>(y0) * gw + x1;
  const size_t i10 = static_cast<size_t>(y1) * gw + x0, i11 = static_cast<size_t>(y1) * gw + x1;
  for (int c = 0; c < channels; ++c) {
    const float* p = map + c * plane;
    out[c] = w00 * p[i00] + w01 * p[i01] + w10 * p[i10] + w11 * p[i11];
  }
}

void KeepTopK(std::vector<Peak>* peaks, int k) {
  std::stable_sort(peaks->begin(), peaks->end(), [](const Peak& a, const Peak& b) {
    if (a.score != b.score) return a.score > b.score;
    if (a.y != b.y) return a.y < b.y;
    return a.x < b.x;
  });
  if (k > 0 && static_cast<int>(peaks->size()) > k) peaks->resize(k);
}

}  // namespace nerfvins::xfeat
