// The pure math around the XFeat network (Potje et al., "XFeat: Accelerated
// Features for Lightweight Image Matching", CVPR 2024): letterboxing the image
// into the network's fixed input, decoding the keypoint logits into a
// full-resolution heatmap, non-maximum suppression, and sampling the dense
// descriptors at keypoints. No OpenCV DNN here (xfeat_extractor.h runs the
// network), so every step is unit-tested on synthetic tensors.
//
// Coordinates. Pixel (0, 0) is the centre of the top-left pixel in every
// image. The network input is S x S (S = 640 for the shipped ONNX file); its
// outputs are on the 1/8 grid G = S / 8. A grid cell (cx, cy) covers input
// pixels 8 cx .. 8 cx + 7, so its centre is at input pixel 8 cx + 3.5, and an
// input pixel x sits at grid coordinate
//     g = (x + 0.5) / 8 - 0.5.
// The letterbox scales the image (W x H) by s = min(S / W, S / H) into the
// top-left corner: content size (w', h') = (round(s W), round(s H)), padding
// to the right and bottom. With sx = w' / W and sy = h' / H (exact per axis)
//     x_input = sx (x + 0.5) - 0.5,   x = (x_input + 0.5) / sx - 0.5.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

namespace nerfvins::xfeat {

/// Where the image lies in the network input.
struct Letterbox {
  int input_size = 640;    ///< S
  int image_width = 0;     ///< W
  int image_height = 0;    ///< H
  int content_width = 0;   ///< w' = round(s W), in [1, S]
  int content_height = 0;  ///< h' = round(s H), in [1, S]
  double scale_x = 1.0;    ///< w' / W
  double scale_y = 1.0;    ///< h' / H

  /// Input pixel of an image pixel and back (see the file comment).
  cv::Point2d ToInput(const cv::Point2d& image_px) const;
  cv::Point2d ToImage(const cv::Point2d& input_px) const;
  /// Whether an input pixel (integer) lies inside the content.
  bool InContent(int x_input, int y_input) const {
    return x_input >= 0 && y_input >= 0 && x_input < content_width && y_input < content_height;
  }
};

/// The letterbox of a W x H image in an S x S input (W, H, S >= 1).
Letterbox ComputeLetterbox(int width, int height, int input_size);

enum class Padding {
  kReflect,   ///< mirror the content (cv::BORDER_REFLECT_101) into the padding
  kConstant,  ///< fill the padding with the content's mean grey level
};

/// The S x S CV_32FC1 input image in [0, 1]: `gray` (CV_8UC1) resized into
/// the content (INTER_AREA when shrinking, INTER_LINEAR when enlarging),
/// padded. Why the padding matters: the network normalizes its input by the
/// mean and standard deviation of the WHOLE S x S image (InstanceNorm), so
/// a black padding would change the contrast the network sees; reflection
/// keeps the statistics close to the content's.
cv::Mat LetterboxImage(const cv::Mat& gray, const Letterbox& lb, Padding padding);

/// Keypoint heatmap from the 65-channel logits on the G x G grid (channel-
/// major, as the network writes them: logits[c * G*G + cy * G + cx]).
/// Softmax over the 65 channels of each cell, the 65th ("dustbin", no
/// keypoint in this cell) dropped, and channel c = 8 dy + dx written to input
/// pixel (8 cx + dx, 8 cy + dy) (depth-to-space, row-major in the cell).
/// Returns a (8 G) x (8 G) CV_32FC1 map of probabilities in [0, 1].
cv::Mat DecodeHeatmap(const float* logits, int grid_height, int grid_width);

/// A local maximum of the heatmap.
struct Peak {
  int x = 0, y = 0;    ///< input pixel
  float heat = 0.0f;   ///< heatmap value
  float score = 0.0f;  ///< ranking score (heat, optionally x reliability)
};

/// Pixels of `heat` inside [0, valid_width) x [0, valid_height) whose value
/// exceeds `threshold` and equals the maximum of its (2 radius + 1)^2 window
/// (pixels outside the valid region count as 0). Ordered by y, then x.
std::vector<Peak> FindPeaks(const cv::Mat& heat, int radius, float threshold, int valid_width,
                            int valid_height);

/// Bilinear sample of a C-channel map on the grid (channel-major,
/// map[c * gh * gw + y * gw + x]) at grid coordinates (gx, gy), clamped to the
/// grid. Writes C values.
void SampleBilinear(const float* map, int channels, int grid_height, int grid_width, double gx,
                    double gy, float* out);

/// Grid coordinate of an input pixel: (x + 0.5) / 8 - 0.5.
inline double InputToGrid(double input_px) { return (input_px + 0.5) / 8.0 - 0.5; }

/// Sorts peaks by score (descending; ties: y, then x) and keeps the first k
/// (k <= 0 keeps all).
void KeepTopK(std::vector<Peak>* peaks, int k);

}  // namespace nerfvins::xfeat
