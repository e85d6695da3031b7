// The estimator's view of a feature detector + descriptor. The plugin host
// adapts descriptor plugins to this interface.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins {

struct FeatureSet {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;  ///< one row per keypoint: CV_8U (binary) or CV_32F
  int norm_type = 0;    ///< cv::NORM_HAMMING or cv::NORM_L2
};

class DescriptorExtractor {
 public:
  virtual ~DescriptorExtractor() = default;
  /// Short plugin name ("orb", "akaze", "xfeat", ...).
  virtual std::string name() const = 0;
  /// Detects and describes features in an 8-bit gray (CV_8UC1) or RGB
  /// (CV_8UC3, R,G,B order) image. `mask` (CV_8UC1, non-zero = allowed) may
  /// be empty; max_features <= 0 means the plugin's configured default.
  /// Not thread-safe: one caller at a time per instance.
  virtual Result<FeatureSet> DetectAndDescribe(const cv::Mat& image,
                                               const cv::Mat& mask = cv::Mat(),
                                               int max_features = 0) = 0;
};

}  // namespace nerfvins
