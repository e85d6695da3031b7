// XFeat keypoints + descriptors through OpenCV DNN (the ONNX file is given by
// path in the config; nothing is downloaded).
//
// What the shipped model is (checked with cv::dnn on
// ../shared/models/xfeat/xfeat.onnx, OpenCV 4.6):
//   input   1 x 3 x 640 x 640 float (fixed: other sizes fail in a Reshape);
//   graph   starts with ReduceMean over the 3 channels (the network works on
//           the grey average, so R,G,B order does not matter) followed by
//           InstanceNormalization (per-image mean / std normalization, so the
//           input scale does not matter either; we feed [0, 1]);
//   outputs three blobs, told apart by their channel count (names are export
//           artefacts: "output", "1266", "266"):
//             64 ch, 80 x 80  dense descriptors (raw, norm ~14; we L2-normalize)
//             65 ch, 80 x 80  keypoint logits (64 cell positions + dustbin)
//              1 ch, 80 x 80  reliability, already in [0, 1] (sigmoid inside)
// The order of the 64 positions inside a cell (c = 8 dy + dx, depth-to-space
// row-major) was confirmed on the model: on a synthetic pattern of squares,
// decoding this way puts twice as many peaks within 2 px of a true corner as
// the transposed order (109 vs 53 of 240 corners).
//
// Pipeline of Extract (xfeat_decode.h has the coordinate conventions):
//   1. grey (RGB is averaged like the network does: (R + G + B) / 3);
//   2. letterbox into S x S (keep aspect, top-left, reflect or mean padding);
//   3. forward pass;
//   4. heatmap = softmax over the 65 logits per cell, dustbin dropped,
//      depth-to-space to S x S; zero outside the content;
//   5. NMS: local maxima of a (2 nms_radius + 1)^2 window above
//      detection_threshold;
//   6. score = heat x reliability (bilinear at the keypoint) when
//      use_reliability, else heat; drop keypoints the mask forbids (nearest
//      image pixel == 0) and those within border_px of the image edge; keep
//      the top max_features by score;
//   7. descriptors: bilinear sample of the 64-channel map at the keypoint's
//      grid coordinate (x + 0.5) / 8 - 0.5, L2-normalized;
//   8. keypoints mapped back to image pixels (x + 0.5) / sx - 0.5.
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "plugins/descriptor_xfeat/xfeat_decode.h"

namespace nerfvins::xfeat {

/// Config keys of the plugin "xfeat" (1:1; unknown keys are errors).
struct XfeatOptions {
  /// Path of the ONNX file. Required.
  std::string model;
  /// Network input side S, multiple of 32 in [64, 2048] (the shipped model
  /// accepts only 640).
  int input_size = 640;
  /// Keypoints kept when detect_describe gets max_features <= 0, [1, 100000].
  int max_features = 1000;
  /// Heatmap threshold of a keypoint, [0, 1).
  double detection_threshold = 0.05;
  /// NMS window half-size in input pixels ((2 r + 1)^2 window), [0, 16].
  int nms_radius = 2;
  /// Rank by heat x reliability (true) or heat alone.
  bool use_reliability = true;
  /// Discard keypoints closer than this to the image edge, image pixels,
  /// [0, 256].
  double border_px = 0.0;
  /// "reflect" | "mean": how the letterbox padding is filled.
  std::string padding = "reflect";

  /// Names the key path: "xfeat.nms_radius must be in [0, 16], got 20".
  Status Validate() const;
};

/// Applies a YAML mapping on top of *options (validated, all-or-nothing).
Status ApplyOptionsYaml(const std::string& yaml, XfeatOptions* options);

struct XfeatFeatures {
  std::vector<cv::KeyPoint>
      keypoints;        ///< response = score; size 8 * image px per input px; angle -1
  cv::Mat descriptors;  ///< N x 64 CV_32F, unit rows
};

/// Timings of the last Extract, milliseconds.
struct XfeatTimings {
  double preprocess_ms = 0, forward_ms = 0, decode_ms = 0;
};

class XfeatExtractor {
 public:
  static constexpr int kDescriptorSize = 64;

  /// Loads and checks the model: NOT_FOUND if the file is missing,
  /// INVALID_ARGUMENT if OpenCV cannot parse it or its outputs are not the
  /// three XFeat blobs at S / 8 (one dry forward pass on a blank input).
  static Result<std::unique_ptr<XfeatExtractor>> Create(const XfeatOptions& options);

  const XfeatOptions& options() const { return options_; }
  const XfeatTimings& timings() const { return timings_; }

  /// image: CV_8UC1 or CV_8UC3 (R,G,B); mask: empty or CV_8UC1 of the image
  /// size; max_features <= 0 uses the option. OpenCV failures -> INTERNAL.
  Result<XfeatFeatures> Extract(const cv::Mat& image, const cv::Mat& mask, int max_features);

  /// Replaces the options that do not need a new network (everything but
  /// model and input_size); returns false if those differ.
  bool UpdateOptions(const XfeatOptions& options);

 private:
  struct Outputs {
    cv::Mat descriptors, logits, reliability;  // 4-D blobs 1 x C x G x G
  };
  explicit XfeatExtractor(const XfeatOptions& options) : options_(options) {}
  Result<Outputs> Forward(const cv::Mat& input);

  XfeatOptions options_;
  cv::dnn::Net net_;
  std::vector<std::string> output_names_;
  XfeatTimings timings_;
};

}  // namespace nerfvins::xfeat
