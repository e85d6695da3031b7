// The five OpenCV descriptor plugins as the server loads them: the ABI
// contract kit, the plugin host's adapter, and matching a real EuRoC frame to
// a rotated + shifted copy of itself.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "server/estimator/map/matcher.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

const std::vector<std::string> kNames = {"orb", "akaze", "brisk", "kaze", "sift"};

PluginHost Host() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  return PluginHost(o);
}

class OpencvDescriptorPlugin : public ::testing::TestWithParam<std::string> {};

TEST_P(OpencvDescriptorPlugin, KeepsTheAbiContract) {
  testkit::DescriptorContractOptions o;
  o.valid_config_yaml = "max_features: 300\n";
  testkit::ExpectDescriptorContract(
      testkit::PluginDir() + "/libnerfvins_descriptor_" + GetParam() + ".so", GetParam(), o);
}

TEST_P(OpencvDescriptorPlugin, LoadsByNameThroughThePluginHost) {
  const PluginHost host = Host();
  auto d = host.CreateDescriptor(GetParam(), "max_features: 200\n");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ((*d)->name(), GetParam());
  EXPECT_EQ((*d)->info().kind, PluginKind::kDescriptor);
  EXPECT_FALSE((*d)->info().version.empty());

  // Config errors reach the caller with the plugin's key path.
  auto bad = host.CreateDescriptor(GetParam(), "max_features: -4\n");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find(GetParam() + ".max_features"), std::string::npos)
      << bad.status().message();
  const Status unknown = (*d)->Configure("no_such_key: 1\n");
  EXPECT_NE(unknown.message().find(GetParam() + ".no_such_key: unknown key"), std::string::npos)
      << unknown.message();
  // configure is all-or-nothing: the instance still works with its old config.
  cv::Mat img(240, 320, CV_8UC1);
  cv::randu(img, 0, 255);
  cv::GaussianBlur(img, img, cv::Size(5, 5), 1.5);
  auto f = (*d)->DetectAndDescribe(img, cv::Mat(), 0);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_GT(f->keypoints.size(), 0u);
  EXPECT_LE(f->keypoints.size(), 200u);
  EXPECT_EQ(f->descriptors.rows, static_cast<int>(f->keypoints.size()));
  ASSERT_TRUE((*d)->Configure("max_features: 20\n").ok());
  f = (*d)->DetectAndDescribe(img, cv::Mat(), 0);
  ASSERT_TRUE(f.ok());
  EXPECT_LE(f->keypoints.size(), 20u);
}

/// The first frame of the shared EuRoC excerpt (752x480 grey).
cv::Mat EurocFrame(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files.empty() ? cv::Mat() : cv::imread(files.front(), cv::IMREAD_GRAYSCALE);
}

TEST_P(OpencvDescriptorPlugin, MatchesARealFrameToAWarpedCopy) {
  NV_REQUIRE_SHARED(dir, "data/euroc_v1_01_start/mav0/cam0/data");
  const cv::Mat frame = EurocFrame(dir);
  ASSERT_FALSE(frame.empty());
  // Rotate 8 degrees about the centre and shift by (11.3, -6.7) px.
  cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(frame.cols / 2.f, frame.rows / 2.f), 8.0, 1.0);
  A.at<double>(0, 2) += 11.3;
  A.at<double>(1, 2) -= 6.7;
  cv::Mat warped;
  cv::warpAffine(frame, warped, A, frame.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::Mat rgb;
  cv::cvtColor(warped, rgb, cv::COLOR_GRAY2RGB);  // the RGB path too

  const PluginHost host = Host();
  auto d = host.CreateDescriptor(GetParam(), "max_features: 1000\n");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  auto a = (*d)->DetectAndDescribe(frame);
  auto b = (*d)->DetectAndDescribe(rgb);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GE(a->keypoints.size(), 200u);
  auto m = MatchFeatures(*a, *b);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  int correct = 0;
  for (const auto& x : *m) {
    const cv::Point2f p = a->keypoints[x.query].pt;
    const cv::Point2f q = b->keypoints[x.train].pt;
    const double ex = A.at<double>(0, 0) * p.x + A.at<double>(0, 1) * p.y + A.at<double>(0, 2);
    const double ey = A.at<double>(1, 0) * p.x + A.at<double>(1, 1) * p.y + A.at<double>(1, 2);
    if (std::hypot(ex - q.x, ey - q.y) < 3.0) ++correct;
  }
  std::printf("[ %s ] %zu / %zu keypoints, %zu matches, %d correct (< 3 px)\n", GetParam().c_str(),
              a->keypoints.size(), b->keypoints.size(), m->size(), correct);
  // Ratio test + mutual check alone (no geometric check). Measured on this
  // frame: orb 79 %, brisk 90 %, kaze 94 %, akaze and sift 98 % correct; the
  // wrong ORB matches are gross (> 20 px) on EuRoC's repetitive texture.
  const double min_fraction = GetParam() == "orb" ? 0.75 : GetParam() == "brisk" ? 0.85 : 0.9;
  EXPECT_GE(correct, 300);
  EXPECT_GE(correct, static_cast<int>(min_fraction * m->size()));
}

INSTANTIATE_TEST_SUITE_P(AllNames, OpencvDescriptorPlugin, ::testing::ValuesIn(kNames),
                         [](const auto& info) { return info.param; });

}  // namespace
}  // namespace nerfvins
