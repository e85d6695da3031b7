// Keyframe images of a map folder (docs/MAP_FORMAT.md: images/000012.png,
// 8-bit PNG), read and written with OpenCV: the map tool writes them, the
// renderer plugins read them.
//
// Header-only, so that the SDK library itself does not depend on OpenCV:
// include it only where you link opencv_imgcodecs and opencv_imgproc. The file
// names and paths are in nerfvins/sdk/map_folder.h (KeyframeImageName,
// ResolveMapPath).
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::map {

/// Decodes the keyframe image at `path` as CV_8UC3 in R, G, B order and checks
/// that its size is the size of `camera` (the frame's camera in
/// transforms.json). DATA_LOSS "<what>: cannot decode image '<path>'" or
/// "<what>: image '<path>' is 10x10 but its camera in transforms.json is 64x48".
/// `what` names the keyframe ("<map>/transforms.json: frames[3]").
inline Result<cv::Mat> ReadKeyframeRgb(const std::string& path, const Camera& camera,
                                       const std::string& what) {
  cv::Mat bgr;
  try {
    bgr = cv::imread(path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return DataLossError(what + ": cannot decode image '" + path + "': " + e.what());
  }
  if (bgr.empty()) return DataLossError(what + ": cannot decode image '" + path + "'");
  if (bgr.cols != camera.width() || bgr.rows != camera.height())
    return DataLossError(what + ": image '" + path + "' is " + std::to_string(bgr.cols) + "x" +
                         std::to_string(bgr.rows) + " but its camera in transforms.json is " +
                         std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

/// Writes a keyframe image (`bgr`: CV_8UC3 in OpenCV's B, G, R order) as PNG
/// with zlib level 3, as nerfvins-map build does. INTERNAL naming the file.
inline Status WriteKeyframePng(const std::string& path, const cv::Mat& bgr) {
  bool written = false;
  try {
    written = cv::imwrite(path, bgr, {cv::IMWRITE_PNG_COMPRESSION, 3});
  } catch (const cv::Exception& e) {
    return InternalError("cannot write '" + path + "': " + e.what());
  }
  if (!written) return InternalError("cannot write '" + path + "'");
  return Status::Ok();
}

}  // namespace nerfvins::map
