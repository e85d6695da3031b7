#include "server/service/frame_decoder.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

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
  // Only 8-bit images (issue 17: a 16-bit PNG doubles the decoded size).
  cv::Mat g16(24, 32, CV_16UC1, cv::Scalar(257 * 40));
  ExpectInvalid(DecodeFrame(Encode(g16, pb::Frame::PNG, ".png"), 32, 24),
                "16-bit samples; only 8-bit images are accepted");
  // Alpha is dropped.
  cv::Mat bgra(24, 32, CV_8UC4, cv::Scalar(10, 100, 200, 7));
  Result<cv::Mat> a = DecodeFrame(Encode(bgra, pb::Frame::PNG, ".png"), 32, 24);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_EQ(a->type(), CV_8UC3);
  EXPECT_EQ(a->at<cv::Vec3b>(1, 1), cv::Vec3b(200, 100, 10));
}

// Issue 17, finding 2: the header is read before anything is decoded.
TEST(FrameDecoder, HeadersAreCheckedBeforeDecoding) {
  cv::Mat big(480, 640, CV_8UC1, cv::Scalar(3));
  pb::Frame png = Encode(big, pb::Frame::PNG, ".png");
  Result<ImageHeader> h = ReadImageHeader(pb::Frame::PNG, png.data());
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->width, 640);
  EXPECT_EQ(h->height, 480);
  EXPECT_EQ(h->bit_depth, 8);
  EXPECT_EQ(h->channels, 1);
  pb::Frame jpg = Encode(ColourImage(), pb::Frame::JPEG, ".jpg");
  h = ReadImageHeader(pb::Frame::JPEG, jpg.data());
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  EXPECT_EQ(h->width, 32);
  EXPECT_EQ(h->height, 24);
  EXPECT_EQ(h->channels, 3);
  // Larger than the calibration, or than the cap: refused from the header.
  ExpectInvalid(DecodeFrame(png, 32, 24), "the PNG image is 640x480");
  ExpectInvalid(DecodeFrame(png, 640, 480, 1000), "above limits.max_image_pixels = 1000");
  // A PNG whose IHDR claims 65535x65535 but whose data is tiny: refused at once.
  std::string bomb = png.data();
  for (int k = 0; k < 4; ++k) {
    bomb[16 + k] = k < 2 ? '\0' : '\xff';
    bomb[20 + k] = k < 2 ? '\0' : '\xff';
  }
  png.set_data(bomb);
  ExpectInvalid(DecodeFrame(png, 640, 480), "the PNG image is 65535x65535");
}

TEST(FrameDecoder, TruncatedImagesAreRefused) {
  cv::Mat img(48, 64, CV_8UC1);
  cv::randu(img, 0, 255);
  for (const auto& [enc, ext, name] :
       {std::tuple{pb::Frame::JPEG, ".jpg", "JPEG"}, std::tuple{pb::Frame::PNG, ".png", "PNG"}}) {
    pb::Frame f = Encode(img, enc, ext);
    ASSERT_TRUE(DecodeFrame(f, 64, 48).ok()) << name;
    for (double frac : {0.5, 0.9}) {
      pb::Frame cut = f;
      cut.set_data(f.data().substr(0, static_cast<size_t>(f.data().size() * frac)));
      ExpectInvalid(DecodeFrame(cut, 64, 48), "truncated");
    }
    pb::Frame last = f;
    last.set_data(f.data().substr(0, f.data().size() - 1));
    ExpectInvalid(DecodeFrame(last, 64, 48), "truncated");
  }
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
                "the PNG image is 32x24");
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
