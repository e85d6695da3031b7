#include "server/service/frame_decoder.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::service {
namespace {

namespace pb = ::nerfvins::v1;

cv::Mat ColourImage() {
  cv::Mat bgr(24, 32, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y)
    for (int x = 0; x < bgr.cols; ++x) bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(10, 100, 200);  // B G R
  return bgr;
}

pb::Frame Encode(const cv::Mat& img, pb::Frame::Encoding enc, const char* ext) {
  pb::Frame f;
  f.set_t_ns(77);
  f.set_encoding(enc);
  std::vector<uchar> buf;
  cv::imencode(ext, img, buf);
  f.set_data(buf.data(), buf.size());
  return f;
}

void ExpectInvalid(const Result<cv::Mat>& r, const std::string& needle) {
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("frame at 77 ns"), std::string::npos) << r.status().message();
}

TEST(FrameDecoder, RawMono8AndRgb8) {
  pb::Frame f;
  f.set_t_ns(77);
  f.set_encoding(pb::Frame::MONO8);
  f.set_width(32);
  f.set_height(24);
  f.set_data(std::string(32 * 24, '\x07'));
  Result<cv::Mat> m = DecodeFrame(f, 32, 24);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->type(), CV_8UC1);
  EXPECT_EQ(m->at<uchar>(5, 5), 7);

  f.set_data(std::string(32 * 24 - 1, '\x07'));
  ExpectInvalid(DecodeFrame(f, 32, 24), "needs 768 bytes, got 767");
  f.set_data(std::string(32 * 24, '\x07'));
  ExpectInvalid(DecodeFrame(f, 64, 24), "calibration says 64x24");
  f.set_width(0);
  ExpectInvalid(DecodeFrame(f, 32, 24), "width and height");

  f.set_encoding(pb::Frame::RGB8);
  f.set_width(32);
  f.set_data(std::string(32 * 24 * 3, '\x01'));
  Result<cv::Mat> rgb = DecodeFrame(f, 32, 24);
  ASSERT_TRUE(rgb.ok());
  EXPECT_EQ(rgb->type(), CV_8UC3);
  f.set_data(std::string(32 * 24, '\x01'));
  ExpectInvalid(DecodeFrame(f, 32, 24), "RGB8");
}

TEST(FrameDecoder, PngAndJpegToRgb) {
  Result<cv::Mat> png = DecodeFrame(Encode(ColourImage(), pb::Frame::PNG, ".png"), 32, 24);
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  ASSERT_EQ(png->type(), CV_8UC3);
  EXPECT_EQ(png->at<cv::Vec3b>(3, 3), cv::Vec3b(200, 100, 10));  // R G B
  Result<cv::Mat> jpg = DecodeFrame(Encode(ColourImage(), pb::Frame::JPEG, ".jpg"), 32, 24);
  ASSERT_TRUE(jpg.ok()) << jpg.status().ToString();
  EXPECT_NEAR(jpg->at<cv::Vec3b>(3, 3)[0], 200, 6);
  cv::Mat grey(24, 32, CV_8UC1, cv::Scalar(99));
  Result<cv::Mat> g = DecodeFrame(Encode(grey, pb::Frame::PNG, ".png"), 32, 24);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->type(), CV_8UC1);
  EXPECT_EQ(g->at<uchar>(0, 0), 99);
  cv::Mat g16(24, 32, CV_16UC1, cv::Scalar(257 * 40));
  Result<cv::Mat> g16d = DecodeFrame(Encode(g16, pb::Frame::PNG, ".png"), 32, 24);
  ASSERT_TRUE(g16d.ok());
  EXPECT_EQ(g16d->type(), CV_8UC1);
  EXPECT_EQ(g16d->at<uchar>(0, 0), 40);
}

TEST(FrameDecoder, BadBytesAndSizes) {
  pb::Frame f;
  f.set_t_ns(77);
  f.set_encoding(pb::Frame::JPEG);
  f.set_data("this is not a jpeg");
  ExpectInvalid(DecodeFrame(f, 32, 24), "cannot decode the JPEG");
  f.set_encoding(pb::Frame::PNG);
  f.set_data("");
  ExpectInvalid(DecodeFrame(f, 32, 24), "PNG data is empty");
  ExpectInvalid(DecodeFrame(Encode(ColourImage(), pb::Frame::PNG, ".png"), 64, 48),
                "decoded PNG image is 32x24");
  pb::Frame sized = Encode(ColourImage(), pb::Frame::PNG, ".png");
  sized.set_width(10);
  sized.set_height(10);
  ExpectInvalid(DecodeFrame(sized, 32, 24), "width/height say 10x10");
  f.set_encoding(pb::Frame::ENCODING_UNSPECIFIED);
  f.set_data("x");
  ExpectInvalid(DecodeFrame(f, 32, 24), "encoding must be");
  // A truncated PNG.
  pb::Frame cut = Encode(ColourImage(), pb::Frame::PNG, ".png");
  cut.set_data(cut.data().substr(0, cut.data().size() / 2));
  ExpectInvalid(DecodeFrame(cut, 32, 24), "PNG");
}

}  // namespace
}  // namespace nerfvins::service
