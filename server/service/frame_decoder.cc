#include "server/service/frame_decoder.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstring>
#include <optional>

namespace nerfvins::service {

namespace pb = ::nerfvins::v1;

namespace {

std::string FrameName(const pb::Frame& f) { return "frame at " + std::to_string(f.t_ns()) + " ns"; }

std::string SizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

Status CheckFrameHeader(const pb::Frame& frame, int expected_width, int expected_height) {
  const std::string name = FrameName(frame);
  const size_t bytes = frame.data().size();
  switch (frame.encoding()) {
    case pb::Frame::MONO8:
    case pb::Frame::RGB8: {
      const int channels = frame.encoding() == pb::Frame::MONO8 ? 1 : 3;
      const char* enc = channels == 1 ? "MONO8" : "RGB8";
      if (frame.width() <= 0 || frame.height() <= 0)
        return InvalidArgumentError(name + ": " + enc + " needs width and height > 0, got " +
                                    SizeText(frame.width(), frame.height()));
      if (frame.width() != expected_width || frame.height() != expected_height)
        return InvalidArgumentError(name + ": image is " + SizeText(frame.width(), frame.height()) +
                                    ", the session's calibration says " +
                                    SizeText(expected_width, expected_height));
      const size_t want = static_cast<size_t>(frame.width()) * frame.height() * channels;
      if (bytes != want)
        return InvalidArgumentError(name + ": " + enc + " " +
                                    SizeText(frame.width(), frame.height()) + " needs " +
                                    std::to_string(want) + " bytes, got " + std::to_string(bytes));
      return Status::Ok();
    }
    case pb::Frame::JPEG:
    case pb::Frame::PNG: {
      const char* enc = frame.encoding() == pb::Frame::JPEG ? "JPEG" : "PNG";
      if (bytes == 0) return InvalidArgumentError(name + ": " + enc + " data is empty");
      if ((frame.width() != 0 || frame.height() != 0) &&
          (frame.width() != expected_width || frame.height() != expected_height))
        return InvalidArgumentError(
            name + ": width/height say " + SizeText(frame.width(), frame.height()) +
            ", the session's calibration says " + SizeText(expected_width, expected_height));
      return Status::Ok();
    }
    default:
      return InvalidArgumentError(name + ": encoding must be MONO8, RGB8, JPEG or PNG, got " +
                                  std::to_string(static_cast<int>(frame.encoding())));
  }
}

namespace {

uint32_t Be32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}
uint16_t Be16(const unsigned char* p) { return static_cast<uint16_t>((p[0] << 8) | p[1]); }

Result<ImageHeader> ReadPngHeader(const std::string& data) {
  static const unsigned char kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
  const auto* d = reinterpret_cast<const unsigned char*>(data.data());
  if (data.size() < 8 + 25 + 12 || std::memcmp(d, kSig, 8) != 0)
    return InvalidArgumentError("not PNG data (no PNG signature and IHDR)");
  if (Be32(d + 8) != 13 || std::memcmp(d + 12, "IHDR", 4) != 0)
    return InvalidArgumentError("the first PNG chunk is not a 13-byte IHDR");
  ImageHeader h;
  const uint32_t w = Be32(d + 16), hh = Be32(d + 20);
  if (w == 0 || hh == 0 || w > (1u << 30) || hh > (1u << 30))
    return InvalidArgumentError("PNG IHDR size " + std::to_string(w) + "x" + std::to_string(hh) +
                                " is out of range");
  h.width = static_cast<int>(w);
  h.height = static_cast<int>(hh);
  h.bit_depth = d[24];
  switch (d[25]) {
    case 0:
      h.channels = 1;
      break;
    case 2:
    case 3:
      h.channels = 3;
      break;
    case 4:
      h.channels = 2;
      break;
    case 6:
      h.channels = 4;
      break;
    default:
      return InvalidArgumentError("PNG colour type " + std::to_string(d[25]) + " is not valid");
  }
  if (std::memcmp(d + data.size() - 12, kIend, 12) != 0)
    return InvalidArgumentError("the PNG data is truncated (it does not end with IEND)");
  return h;
}

Result<ImageHeader> ReadJpegHeader(const std::string& data) {
  const auto* d = reinterpret_cast<const unsigned char*>(data.data());
  const size_t n = data.size();
  if (n < 4 || d[0] != 0xff || d[1] != 0xd8)
    return InvalidArgumentError("not JPEG data (no SOI marker)");
  std::optional<ImageHeader> header;
  size_t i = 2;
  bool scan = false;
  while (i < n) {
    if (d[i] != 0xff)
      return InvalidArgumentError("JPEG marker expected at byte " + std::to_string(i));
    while (i < n && d[i] == 0xff) ++i;  // fill bytes
    if (i >= n) break;
    const unsigned char m = d[i++];
    if (m == 0x01 || (m >= 0xd0 && m <= 0xd7)) continue;  // no length
    if (m == 0xd9) break;                                 // EOI before a scan
    if (i + 2 > n) break;
    const size_t len = Be16(d + i);
    if (len < 2 || i + len > n) break;
    const bool sof = m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc;
    if (sof) {
      if (len < 8) return InvalidArgumentError("JPEG SOF segment is too short");
      ImageHeader h;
      h.bit_depth = d[i + 2];
      h.height = Be16(d + i + 3);
      h.width = Be16(d + i + 5);
      h.channels = d[i + 7];
      if (h.width == 0 || h.height == 0)
        return InvalidArgumentError("JPEG SOF size " + std::to_string(h.width) + "x" +
                                    std::to_string(h.height) +
                                    " is not supported (DNL-defined height or an empty image)");
      if (h.channels != 1 && h.channels != 3)
        return InvalidArgumentError("JPEG with " + std::to_string(h.channels) +
                                    " components is not supported (1 grey or 3 colour)");
      header = h;
    }
    if (m == 0xda) {  // SOS: entropy-coded data follows
      scan = true;
      break;
    }
    i += len;
  }
  if (!header) return InvalidArgumentError("no JPEG SOF segment (image size) before the scan");
  if (!scan) return InvalidArgumentError("the JPEG data is truncated (no scan)");
  if (d[n - 2] != 0xff || d[n - 1] != 0xd9)
    return InvalidArgumentError("the JPEG data is truncated (it does not end with EOI)");
  return *header;
}

}  // namespace

Result<ImageHeader> ReadImageHeader(pb::Frame::Encoding encoding, const std::string& data) {
  if (encoding == pb::Frame::PNG) return ReadPngHeader(data);
  if (encoding == pb::Frame::JPEG) return ReadJpegHeader(data);
  return InvalidArgumentError("ReadImageHeader: only JPEG and PNG have a header");
}

Result<cv::Mat> DecodeFrame(const pb::Frame& frame, int expected_width, int expected_height,
                            int64_t max_pixels) {
  NV_RETURN_IF_ERROR(CheckFrameHeader(frame, expected_width, expected_height));
  const std::string& data = frame.data();
  if (frame.encoding() == pb::Frame::MONO8) {
    cv::Mat m(frame.height(), frame.width(), CV_8UC1, const_cast<char*>(data.data()));
    return m.clone();
  }
  if (frame.encoding() == pb::Frame::RGB8) {
    cv::Mat m(frame.height(), frame.width(), CV_8UC3, const_cast<char*>(data.data()));
    return m.clone();
  }
  const char* enc = frame.encoding() == pb::Frame::JPEG ? "JPEG" : "PNG";
  const std::string what = FrameName(frame) + ": cannot decode the " + enc + " data (" +
                           std::to_string(data.size()) + " bytes): ";
  Result<ImageHeader> h = ReadImageHeader(frame.encoding(), data);
  if (!h.ok()) return InvalidArgumentError(what + h.status().message());
  // Size and depth from the header, before a single pixel is decoded.
  if (static_cast<int64_t>(h->width) * h->height > max_pixels)
    return InvalidArgumentError(FrameName(frame) + ": the " + enc + " image is " +
                                SizeText(h->width, h->height) +
                                ", above limits.max_image_pixels = " + std::to_string(max_pixels));
  if (h->width != expected_width || h->height != expected_height)
    return InvalidArgumentError(
        FrameName(frame) + ": the " + enc + " image is " + SizeText(h->width, h->height) +
        ", the session's calibration says " + SizeText(expected_width, expected_height));
  if (h->bit_depth != 8)
    return InvalidArgumentError(FrameName(frame) + ": the " + enc + " image has " +
                                std::to_string(h->bit_depth) +
                                "-bit samples; only 8-bit images are accepted");
  const bool grey = h->channels <= 2;
  // Into a buffer of the expected size (imdecode reuses it as it matches).
  cv::Mat decoded(expected_height, expected_width, grey ? CV_8UC1 : CV_8UC3);
  const int flags =
      (grey ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR) | cv::IMREAD_IGNORE_ORIENTATION;
  try {
    const cv::Mat buf(1, static_cast<int>(data.size()), CV_8UC1, const_cast<char*>(data.data()));
    cv::imdecode(buf, flags, &decoded);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError(what + e.what());
  }
  if (decoded.empty() || decoded.cols != expected_width || decoded.rows != expected_height ||
      decoded.depth() != CV_8U)
    return InvalidArgumentError(what + "the decoder failed");
  if (grey) return decoded;
  cv::Mat out;
  cv::cvtColor(decoded, out, cv::COLOR_BGR2RGB);
  return out;
}

}  // namespace nerfvins::service
