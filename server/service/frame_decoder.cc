#include "server/service/frame_decoder.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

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

Result<cv::Mat> DecodeFrame(const pb::Frame& frame, int expected_width, int expected_height) {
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
  cv::Mat decoded;
  try {
    const cv::Mat buf(1, static_cast<int>(data.size()), CV_8UC1, const_cast<char*>(data.data()));
    decoded = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return InvalidArgumentError(FrameName(frame) + ": cannot decode the " + enc + " data (" +
                                std::to_string(data.size()) + " bytes): " + e.what());
  }
  if (decoded.empty())
    return InvalidArgumentError(FrameName(frame) + ": cannot decode the " + enc + " data (" +
                                std::to_string(data.size()) + " bytes)");
  if (decoded.cols != expected_width || decoded.rows != expected_height)
    return InvalidArgumentError(FrameName(frame) + ": the decoded " + enc + " image is " +
                                SizeText(decoded.cols, decoded.rows) +
                                ", the session's calibration says " +
                                SizeText(expected_width, expected_height));
  if (decoded.depth() != CV_8U) {
    cv::Mat scaled;
    decoded.convertTo(scaled, CV_8U, decoded.depth() == CV_16U ? 1.0 / 257.0 : 1.0);
    decoded = scaled;
  }
  cv::Mat out;
  switch (decoded.channels()) {
    case 1:
      out = decoded;
      break;
    case 3:
      cv::cvtColor(decoded, out, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(decoded, out, cv::COLOR_BGRA2RGB);
      break;
    case 2: {
      std::vector<cv::Mat> ch;
      cv::split(decoded, ch);  // grey + alpha
      out = ch[0];
      break;
    }
    default:
      return InvalidArgumentError(FrameName(frame) + ": the decoded " + enc + " image has " +
                                  std::to_string(decoded.channels()) + " channels");
  }
  return out;
}

}  // namespace nerfvins::service
