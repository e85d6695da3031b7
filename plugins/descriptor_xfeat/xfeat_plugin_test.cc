// The XFeat plugin with the real network (../shared/models/xfeat/xfeat.onnx)
// on real EuRoC frames (../shared/data/euroc_v1_01_start). Skips loudly when
// the shared data is missing.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plugins/descriptor_xfeat/xfeat_extractor.h"
#include "server/estimator/map/matcher.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

constexpr const char* kModelRel = "models/xfeat/xfeat.onnx";
constexpr const char* kFramesRel = "data/euroc_v1_01_start/mav0/cam0/data";

PluginHost Host() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  return PluginHost(o);
}

std::vector<std::string> Frames(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(XfeatPlugin, KeepsTheAbiContract) {
  NV_REQUIRE_SHARED(model, kModelRel);
  testkit::DescriptorContractOptions o;
  o.valid_config_yaml = "model: " + model + "\nmax_features: 300\n";
  testkit::ExpectDescriptorContract(testkit::PluginDir() + "/libnerfvins_descriptor_xfeat.so",
                                    "xfeat", o);
}

TEST(XfeatPlugin, ModelErrorsAreClearNotCrashes) {
  const PluginHost host = Host();
  auto none = host.CreateDescriptor("xfeat", "max_features: 10\n");
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(none.status().message().find("xfeat.model is required"), std::string::npos)
      << none.status().message();

  auto missing = host.CreateDescriptor("xfeat", "model: /nonexistent/xfeat.onnx\n");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("/nonexistent/xfeat.onnx"), std::string::npos)
      << missing.status().message();

  const std::string dir = testkit::MakeTempDir("xfeat_bad_model");
  const std::string garbage = dir + "/garbage.onnx";
  {
    std::ofstream f(garbage, std::ios::binary);
    f << "this is not an ONNX protobuf\x01\x02\x03 at all";
  }
  auto bad = host.CreateDescriptor("xfeat", "model: " + garbage + "\n");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("cannot load ONNX file"), std::string::npos)
      << bad.status().message();
  // A real ONNX file at a size it does not accept fails at create, naming it.
  NV_REQUIRE_SHARED(model, kModelRel);
  auto wrong_size = host.CreateDescriptor("xfeat", "model: " + model + "\ninput_size: 320\n");
  ASSERT_FALSE(wrong_size.ok());
  EXPECT_NE(wrong_size.status().message().find("not a usable XFeat network"), std::string::npos)
      << wrong_size.status().message();
  auto bad_key = host.CreateDescriptor("xfeat", "model: " + model + "\nnms_radius: 40\n");
  ASSERT_FALSE(bad_key.ok());
  EXPECT_NE(bad_key.status().message().find("xfeat.nms_radius must be in [0, 16]"),
            std::string::npos);
}

TEST(XfeatPlugin, RealEurocFrameGivesUnitDescriptorsInsideTheImage) {
  NV_REQUIRE_SHARED(model, kModelRel);
  NV_REQUIRE_SHARED(dir, kFramesRel);
  const std::vector<std::string> files = Frames(dir);
  ASSERT_FALSE(files.empty());
  const cv::Mat frame = cv::imread(files[files.size() / 2], cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(frame.cols, 752);
  const PluginHost host = Host();
  auto d = host.CreateDescriptor("xfeat", "model: " + model + "\nmax_features: 1000\n");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ((*d)->name(), "xfeat");
  auto f = (*d)->DetectAndDescribe(frame);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  std::printf("xfeat: %zu keypoints on a 752x480 EuRoC frame\n", f->keypoints.size());
  EXPECT_GE(f->keypoints.size(), 200u);
  EXPECT_LE(f->keypoints.size(), 1000u);
  EXPECT_EQ(f->norm_type, cv::NORM_L2);
  ASSERT_EQ(f->descriptors.type(), CV_32F);
  ASSERT_EQ(f->descriptors.cols, 64);
  ASSERT_EQ(f->descriptors.rows, static_cast<int>(f->keypoints.size()));
  int bad_norm = 0, outside = 0;
  for (int i = 0; i < f->descriptors.rows; ++i)
    if (std::abs(cv::norm(f->descriptors.row(i)) - 1.0) > 1e-4) ++bad_norm;
  for (const cv::KeyPoint& k : f->keypoints)
    if (!(k.pt.x >= -0.5f && k.pt.y >= -0.5f && k.pt.x < 751.5f && k.pt.y < 479.5f)) ++outside;
  EXPECT_EQ(bad_norm, 0);
  EXPECT_EQ(outside, 0);
  for (size_t i = 1; i < f->keypoints.size(); ++i)
    EXPECT_GE(f->keypoints[i - 1].response, f->keypoints[i].response);
  // Keypoints cover the image, not only the letterbox's top-left.
  int bottom_quarter = 0, right_quarter = 0;
  for (const cv::KeyPoint& k : f->keypoints) {
    bottom_quarter += k.pt.y > 360.0f;
    right_quarter += k.pt.x > 564.0f;
  }
  EXPECT_GT(bottom_quarter, 20);
  EXPECT_GT(right_quarter, 20);

  // Grey and the same image as RGB give the same features (the network
  // averages the channels).
  cv::Mat rgb;
  cv::cvtColor(frame, rgb, cv::COLOR_GRAY2RGB);
  auto g = (*d)->DetectAndDescribe(rgb);
  ASSERT_TRUE(g.ok());
  ASSERT_EQ(g->keypoints.size(), f->keypoints.size());
  EXPECT_LT(cv::norm(g->descriptors, f->descriptors, cv::NORM_INF), 1e-6);

  // max_features and the mask.
  cv::Mat mask = cv::Mat::zeros(frame.size(), CV_8UC1);
  mask(cv::Rect(0, 0, 376, 480)).setTo(255);
  auto h = (*d)->DetectAndDescribe(frame, mask, 150);
  ASSERT_TRUE(h.ok());
  EXPECT_EQ(h->keypoints.size(), 150u);
  for (const cv::KeyPoint& k : h->keypoints) EXPECT_LT(k.pt.x, 376.5f);
}

struct Warp {
  double angle_deg, tx, ty, scale;
};

TEST(XfeatPlugin, MatchesARealFrameToAShiftedRotatedCopy) {
  NV_REQUIRE_SHARED(model, kModelRel);
  NV_REQUIRE_SHARED(dir, kFramesRel);
  const std::vector<std::string> files = Frames(dir);
  ASSERT_FALSE(files.empty());
  const cv::Mat frame = cv::imread(files.front(), cv::IMREAD_GRAYSCALE);
  const PluginHost host = Host();
  auto d = host.CreateDescriptor("xfeat", "model: " + model + "\nmax_features: 1000\n");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  auto a = (*d)->DetectAndDescribe(frame);
  ASSERT_TRUE(a.ok());
  // XFeat is not rotation invariant: small in-plane rotations only (the map
  // update's render is 10 cm beside the camera, same orientation).
  for (const Warp& w :
       {Warp{0.0, 13.0, -7.0, 1.0}, Warp{5.0, -9.4, 6.3, 1.0}, Warp{-3.0, 4.6, 2.2, 0.9}}) {
    SCOPED_TRACE("angle " + std::to_string(w.angle_deg) + " shift " + std::to_string(w.tx));
    cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(frame.cols / 2.f, frame.rows / 2.f),
                                        w.angle_deg, w.scale);
    A.at<double>(0, 2) += w.tx;
    A.at<double>(1, 2) += w.ty;
    cv::Mat warped;
    cv::warpAffine(frame, warped, A, frame.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    auto b = (*d)->DetectAndDescribe(warped);
    ASSERT_TRUE(b.ok());
    auto m = MatchFeatures(*a, *b);
    ASSERT_TRUE(m.ok());
    int within3 = 0, within4 = 0, gross = 0;
    for (const auto& x : *m) {
      const cv::Point2f p = a->keypoints[x.query].pt, q = b->keypoints[x.train].pt;
      const double ex = A.at<double>(0, 0) * p.x + A.at<double>(0, 1) * p.y + A.at<double>(0, 2);
      const double ey = A.at<double>(1, 0) * p.x + A.at<double>(1, 1) * p.y + A.at<double>(1, 2);
      const double e = std::hypot(ex - q.x, ey - q.y);
      within3 += e < 3.0;
      within4 += e < 4.0;
      gross += e >= 10.0;
    }
    std::printf(
        "xfeat warp (%.1f deg, %.1f, %.1f, x%.2f): %zu matches, %d / %d within 3 / 4 px, "
        "%d beyond 10 px\n",
        w.angle_deg, w.tx, w.ty, w.scale, m->size(), within3, within4, gross);
    // XFeat's keypoints come from a 1/8-resolution head: under shifts that are
    // not multiples of the 8 px cell (in the 640 px network input; 752 px
    // frames are scaled by 0.85) a part of them moves by a few pixels or is
    // not re-detected, and its descriptor then matches a neighbouring
    // keypoint 3-10 px off (measured: 67-84 % of the matches within 3 px).
    // Correct = within half a cell in image pixels (4 px); gross errors are
    // rare. (Measured here: 79 %, 88 %, 93 % within 4 px; the margins leave
    // room for OpenCV DNN's CPU-dependent kernels.)
    EXPECT_GE(within4, 150);
    EXPECT_GE(within4, static_cast<int>(0.7 * m->size()));
    EXPECT_LE(gross, static_cast<int>(0.05 * m->size()));
  }
}

}  // namespace
}  // namespace nerfvins
