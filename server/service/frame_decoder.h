// Decoding of camera frames from the wire (nerfvins.v1.Frame) into cv::Mat.
//
//   MONO8  raw, width*height bytes        -> CV_8UC1
//   RGB8   raw, width*height*3 bytes, RGB -> CV_8UC3 (R, G, B order kept)
//   JPEG   cv::imdecode                   -> CV_8UC1 (grey JPEG) or CV_8UC3 RGB
//   PNG    cv::imdecode                   -> CV_8UC1 (grey PNG) or CV_8UC3 RGB
// Colour images decoded from JPEG/PNG are converted from OpenCV's BGR to RGB
// (the estimator's and the plugins' colour order); 16-bit or alpha PNGs are
// reduced to 8-bit grey / RGB.
//
// Errors are INVALID_ARGUMENT and name the frame stamp and what was wrong
// (encoding, byte count vs width*height, undecodable bytes, the size vs the
// session's calibration).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "nerfvins/sdk/status.h"
#include "nerfvins/v1/localization.pb.h"

namespace nerfvins::service {

/// Cheap checks that need no decoding: a known encoding, non-empty data, raw
/// sizes (width, height > 0 and the byte count), and for JPEG/PNG the
/// width/height fields (if set) equal to the expected size. `expected_width`
/// / `expected_height` (> 0) are the calibration's image size.
Status CheckFrameHeader(const nerfvins::v1::Frame& frame, int expected_width, int expected_height);

/// Full decode (includes CheckFrameHeader) into a CV_8UC1 or CV_8UC3 (RGB)
/// image of exactly expected_width x expected_height.
Result<cv::Mat> DecodeFrame(const nerfvins::v1::Frame& frame, int expected_width,
                            int expected_height);

}  // namespace nerfvins::service
