// Decoding of camera frames from the wire (nerfvins.v1.Frame) into cv::Mat.
//
//   MONO8  raw, width*height bytes        -> CV_8UC1
//   RGB8   raw, width*height*3 bytes, RGB -> CV_8UC3 (R, G, B order kept)
//   JPEG   cv::imdecode                   -> CV_8UC1 (grey JPEG) or CV_8UC3 RGB
//   PNG    cv::imdecode                   -> CV_8UC1 (grey PNG) or CV_8UC3 RGB
// Colour images decoded from JPEG/PNG are converted from OpenCV's BGR to RGB
// (the estimator's and the plugins' colour order); alpha is dropped.
//
// Decompression bombs (issue 17, finding 2): a JPEG/PNG is never decoded
// before its header has been read (ReadImageHeader: PNG IHDR, JPEG SOFn) and
// its size equals the session's camera size and stays within
// limits.max_image_pixels, and its bit depth is 8 (16-bit PNGs and 12-bit
// JPEGs are refused). The decoder writes into a buffer of the expected size.
// Truncated images are refused: a PNG must end with its IEND chunk, a JPEG
// with the EOI marker after its scan (libjpeg would fill a cut image with
// grey and call it a frame).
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

/// What a JPEG/PNG header says.
struct ImageHeader {
  int width = 0;
  int height = 0;
  int bit_depth = 0;  ///< bits per sample (PNG bit depth, JPEG precision)
  int channels = 0;   ///< 1 grey, 2 grey + alpha, 3 colour, 4 colour + alpha (PNG palette: 3)
};

/// Parses the header of JPEG (SOI, segments up to the first SOFn) or PNG
/// (signature, IHDR) data and checks that the data is complete (PNG: ends
/// with IEND; JPEG: has a scan and ends with EOI). No pixel is decoded.
/// INVALID_ARGUMENT saying what is wrong.
Result<ImageHeader> ReadImageHeader(nerfvins::v1::Frame::Encoding encoding,
                                    const std::string& data);

/// Cheap checks that need no decoding: a known encoding, non-empty data, raw
/// sizes (width, height > 0 and the byte count), and for JPEG/PNG the
/// width/height fields (if set) equal to the expected size. `expected_width`
/// / `expected_height` (> 0) are the calibration's image size.
Status CheckFrameHeader(const nerfvins::v1::Frame& frame, int expected_width, int expected_height);

/// Full decode (includes CheckFrameHeader; JPEG/PNG: ReadImageHeader and its
/// checks before decoding) into a CV_8UC1 or CV_8UC3 (RGB) image of exactly
/// expected_width x expected_height. `max_pixels`: limits.max_image_pixels.
Result<cv::Mat> DecodeFrame(const nerfvins::v1::Frame& frame, int expected_width,
                            int expected_height, int64_t max_pixels = int64_t{1} << 28);

}  // namespace nerfvins::service
