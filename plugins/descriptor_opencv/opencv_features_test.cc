#include "plugins/descriptor_opencv/opencv_features.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

namespace nerfvins::cvfeatures {
namespace {

/// A seeded image with many corners and blobs: random filled rectangles and
/// circles of random grey levels on a gradient, slightly blurred.
cv::Mat TexturedImage(int w, int h, uint32_t seed) {
  std::mt19937 rng(seed);
  cv::Mat img(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) img.at<uint8_t>(y, x) = static_cast<uint8_t>(60 + (x + y) % 80);
  std::uniform_int_distribution<int> ux(0, w - 1), uy(0, h - 1), size(4, 40), grey(0, 255);
  for (int i = 0; i < w * h / 600; ++i) {
    const cv::Point p(ux(rng), uy(rng));
    if (i % 2 == 0)
      cv::rectangle(img, cv::Rect(p.x, p.y, size(rng), size(rng)), cv::Scalar(grey(rng)),
                    cv::FILLED);
    else
      cv::circle(img, p, size(rng) / 2, cv::Scalar(grey(rng)), cv::FILLED);
  }
  cv::GaussianBlur(img, img, cv::Size(3, 3), 0.8);
  return img;
}

const std::vector<Algorithm> kAll = {Algorithm::kOrb, Algorithm::kAkaze, Algorithm::kBrisk,
                                     Algorithm::kKaze, Algorithm::kSift};

FeatureOptions Defaults(Algorithm a) {
  FeatureOptions o;
  o.algorithm = a;
  return o;
}

TEST(OpencvFeatureOptions, NamesRoundTrip) {
  for (Algorithm a : kAll) {
    auto p = ParseAlgorithm(AlgorithmName(a));
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(*p, a);
    EXPECT_TRUE(Defaults(a).Validate().ok()) << AlgorithmName(a);
    EXPECT_EQ(AllowedKeys(a).front(), "max_features");
  }
  EXPECT_FALSE(ParseAlgorithm("surf").ok());
}

TEST(OpencvFeatureOptions, YamlMapsKeysOneToOne) {
  FeatureOptions o = Defaults(Algorithm::kOrb);
  ASSERT_TRUE(ApplyOptionsYaml("max_features: 321\nn_levels: 4\nscale_factor: 1.5\n"
                               "score_type: fast\nfast_threshold: 12\nedge_threshold: 19\n"
                               "patch_size: 19\nfirst_level: 1\nwta_k: 2\n",
                               &o)
                  .ok());
  EXPECT_EQ(o.max_features, 321);
  EXPECT_EQ(o.orb.n_levels, 4);
  EXPECT_DOUBLE_EQ(o.orb.scale_factor, 1.5);
  EXPECT_EQ(o.orb.score_type, "fast");
  EXPECT_EQ(o.orb.fast_threshold, 12);
  EXPECT_EQ(o.orb.edge_threshold, 19);
  EXPECT_EQ(o.orb.patch_size, 19);
  EXPECT_EQ(o.orb.first_level, 1);

  FeatureOptions a = Defaults(Algorithm::kAkaze);
  ASSERT_TRUE(ApplyOptionsYaml("descriptor_type: kaze_upright\nthreshold: 0.002\n"
                               "n_octaves: 3\nn_octave_layers: 2\ndiffusivity: charbonnier\n"
                               "descriptor_channels: 2\ndescriptor_size: 100\n",
                               &a)
                  .ok());
  EXPECT_EQ(a.akaze.descriptor_type, "kaze_upright");
  EXPECT_EQ(a.akaze.descriptor_size, 100);
  EXPECT_EQ(a.akaze.descriptor_channels, 2);
  EXPECT_EQ(a.akaze.diffusivity, "charbonnier");

  FeatureOptions s = Defaults(Algorithm::kSift);
  ASSERT_TRUE(ApplyOptionsYaml("contrast_threshold: 0.02\nedge_threshold: 12\nsigma: 1.2\n"
                               "n_octave_layers: 4\n",
                               &s)
                  .ok());
  EXPECT_DOUBLE_EQ(s.sift.contrast_threshold, 0.02);
  FeatureOptions b = Defaults(Algorithm::kBrisk);
  ASSERT_TRUE(ApplyOptionsYaml("threshold: 40\noctaves: 2\npattern_scale: 1.3\n", &b).ok());
  EXPECT_EQ(b.brisk.threshold, 40);
  FeatureOptions k = Defaults(Algorithm::kKaze);
  ASSERT_TRUE(ApplyOptionsYaml("extended: true\nupright: true\nthreshold: 0.0005\n", &k).ok());
  EXPECT_TRUE(k.kaze.extended);
  EXPECT_TRUE(k.kaze.upright);
  // Empty documents keep everything.
  FeatureOptions e = Defaults(Algorithm::kKaze);
  ASSERT_TRUE(ApplyOptionsYaml("", &e).ok());
  ASSERT_TRUE(ApplyOptionsYaml("# nothing\n", &e).ok());
  EXPECT_EQ(e.max_features, 1000);
}

TEST(OpencvFeatureOptions, ErrorsNameTheKeyPath) {
  struct Case {
    Algorithm a;
    std::string yaml, expect;
  };
  const std::vector<Case> cases = {
      {Algorithm::kOrb, "n_levels: 0\n", "orb.n_levels must be in [1, 32], got 0"},
      {Algorithm::kOrb, "wta_k: 3\n", "orb.wta_k must be 2"},
      {Algorithm::kOrb, "score_type: best\n", "orb.score_type must be harris or fast"},
      {Algorithm::kOrb, "n_levles: 3\n", "orb.n_levles: unknown key"},
      {Algorithm::kOrb, "contrast_threshold: 0.1\n", "orb accepts: max_features"},
      {Algorithm::kOrb, "first_level: 8\n", "orb.first_level must be in [0, 7]"},
      {Algorithm::kSift, "max_features: 0\n", "sift.max_features must be in [1, 100000]"},
      {Algorithm::kSift, "sigma: abc\n", "sift.sigma"},
      {Algorithm::kAkaze, "descriptor_type: surf\n", "akaze.descriptor_type must be mldb"},
      {Algorithm::kAkaze, "descriptor_size: 500\n", "akaze.descriptor_size must be in [0, 486]"},
      {Algorithm::kAkaze, "diffusivity: heat\n", "akaze.diffusivity must be pm_g1"},
      {Algorithm::kKaze, "threshold: 0\n", "kaze.threshold must be in (0, 1]"},
      {Algorithm::kKaze, "extended: maybe\n", "kaze.extended"},
      {Algorithm::kBrisk, "pattern_scale: -1\n", "brisk.pattern_scale must be in (0, 10]"},
      {Algorithm::kBrisk, "- a\n- b\n", "must be a YAML mapping"},
      {Algorithm::kBrisk, "{ bad: [yaml", "brisk config"},
  };
  for (const Case& c : cases) {
    FeatureOptions o = Defaults(c.a);
    const FeatureOptions before = o;
    const Status s = ApplyOptionsYaml(c.yaml, &o);
    ASSERT_FALSE(s.ok()) << c.yaml;
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_NE(s.message().find(c.expect), std::string::npos)
        << "yaml: " << c.yaml << "\nmessage: " << s.message() << "\nexpected: " << c.expect;
    EXPECT_EQ(o.max_features, before.max_features) << "options changed on error";
  }
}

TEST(SelectStrongest, OrdersByResponseCapsAndMasks) {
  Features f;
  f.norm_type = cv::NORM_HAMMING;
  f.descriptor_type = CV_8U;
  f.descriptor_size = 1;
  const std::vector<std::array<float, 3>> kps = {
      {10, 10, 0.5f}, {20, 10, 0.9f}, {30, 10, 0.9f},
      {30, 5, 0.9f},  {5, 40, 0.1f},  {99.6f, 10, 5.0f} /* outside a 100-wide image */,
      {60, 10, 0.7f} /* masked */};
  f.descriptors.create(static_cast<int>(kps.size()), 1, CV_8U);
  for (size_t i = 0; i < kps.size(); ++i) {
    f.keypoints.emplace_back(kps[i][0], kps[i][1], 7.f, -1.f, kps[i][2]);
    f.descriptors.at<uint8_t>(static_cast<int>(i), 0) = static_cast<uint8_t>(i);
  }
  cv::Mat mask(50, 100, CV_8UC1, cv::Scalar(255));
  mask(cv::Rect(50, 0, 20, 50)).setTo(0);
  Features g = f;
  SelectStrongest(100, 50, mask, 4, &g);
  ASSERT_EQ(g.keypoints.size(), 4u);
  // 0.9 (y 5) < 0.9 (y 10, x 20) < 0.9 (y 10, x 30) < 0.5.
  const std::vector<int> expected = {3, 1, 2, 0};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(g.descriptors.at<uint8_t>(i, 0), expected[i]) << i;
    EXPECT_EQ(g.keypoints[i].pt, f.keypoints[expected[i]].pt);
  }
  Features h = f;
  SelectStrongest(100, 50, cv::Mat(), 0, &h);
  EXPECT_EQ(h.keypoints.size(), 6u) << "only the outside keypoint is dropped";
}

TEST(FeatureExtractor, EveryAlgorithmDescribesATexturedImage) {
  const cv::Mat img = TexturedImage(400, 300, 1);
  struct Expect {
    Algorithm a;
    int type, size, norm;
  };
  for (const Expect& e : {Expect{Algorithm::kOrb, CV_8U, 32, cv::NORM_HAMMING},
                          Expect{Algorithm::kAkaze, CV_8U, 61, cv::NORM_HAMMING},
                          Expect{Algorithm::kBrisk, CV_8U, 64, cv::NORM_HAMMING},
                          Expect{Algorithm::kKaze, CV_32F, 64, cv::NORM_L2},
                          Expect{Algorithm::kSift, CV_32F, 128, cv::NORM_L2}}) {
    SCOPED_TRACE(AlgorithmName(e.a));
    FeatureOptions o = Defaults(e.a);
    o.max_features = 150;
    auto x = FeatureExtractor::Create(o);
    ASSERT_TRUE(x.ok());
    auto f = (*x)->Extract(img, cv::Mat(), 0);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    EXPECT_GT(f->keypoints.size(), 50u);
    EXPECT_LE(f->keypoints.size(), 150u);
    EXPECT_EQ(f->descriptors.rows, static_cast<int>(f->keypoints.size()));
    EXPECT_EQ(f->descriptors.type(), e.type);
    EXPECT_EQ(f->descriptors.cols, e.size);
    EXPECT_EQ(f->descriptor_size, e.size);
    EXPECT_EQ(f->descriptor_type, e.type);
    EXPECT_EQ(f->norm_type, e.norm);
    EXPECT_TRUE(f->descriptors.isContinuous());
    for (size_t i = 1; i < f->keypoints.size(); ++i)
      EXPECT_GE(f->keypoints[i - 1].response, f->keypoints[i].response) << "not strongest first";
    for (const cv::KeyPoint& k : f->keypoints) {
      EXPECT_TRUE(k.angle == -1.0f || (k.angle >= 0.0f && k.angle < 360.0f)) << k.angle;
      EXPECT_GE(k.pt.x, -0.5f);
      EXPECT_LT(k.pt.x, img.cols - 0.5f);
      EXPECT_GE(k.octave, -1);
      EXPECT_LT(k.octave, 32);
    }
    // The per-call cap overrides the configured one; a mask is respected.
    cv::Mat mask = cv::Mat::zeros(img.size(), CV_8UC1);
    mask(cv::Rect(0, 0, 200, 300)).setTo(255);
    auto g = (*x)->Extract(img, mask, 40);
    ASSERT_TRUE(g.ok());
    EXPECT_GT(g->keypoints.size(), 10u);
    EXPECT_LE(g->keypoints.size(), 40u);
    for (const cv::KeyPoint& k : g->keypoints) EXPECT_LT(k.pt.x, 200.5f);
    // Deterministic.
    auto f2 = (*x)->Extract(img, cv::Mat(), 0);
    ASSERT_TRUE(f2.ok());
    ASSERT_EQ(f2->keypoints.size(), f->keypoints.size());
    EXPECT_EQ(cv::norm(f2->descriptors, f->descriptors, cv::NORM_INF), 0.0);
  }
}

TEST(FeatureExtractor, DescriptorVariants) {
  const cv::Mat img = TexturedImage(320, 240, 2);
  FeatureOptions o = Defaults(Algorithm::kAkaze);
  o.akaze.descriptor_type = "kaze";
  auto x = FeatureExtractor::Create(o);
  ASSERT_TRUE(x.ok());
  auto f = (*x)->Extract(img, cv::Mat(), 0);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->descriptors.type(), CV_32F);
  EXPECT_EQ(f->descriptor_size, 64);
  EXPECT_EQ(f->norm_type, cv::NORM_L2);

  o = Defaults(Algorithm::kKaze);
  o.kaze.extended = true;
  x = FeatureExtractor::Create(o);
  ASSERT_TRUE(x.ok());
  f = (*x)->Extract(img, cv::Mat(), 0);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->descriptor_size, 128);

  o = Defaults(Algorithm::kAkaze);
  o.akaze.descriptor_size = 256;  // bits
  x = FeatureExtractor::Create(o);
  ASSERT_TRUE(x.ok());
  f = (*x)->Extract(img, cv::Mat(), 0);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->descriptor_size, 32);
}

TEST(FeatureExtractor, TinyAndFlatImagesGiveNoFeatures) {
  for (Algorithm a : kAll) {
    SCOPED_TRACE(AlgorithmName(a));
    auto x = FeatureExtractor::Create(Defaults(a));
    ASSERT_TRUE(x.ok());
    for (int side : {1, 5, 15, 16, 17, 24, 40}) {
      const cv::Mat img = TexturedImage(side, side, 3);
      auto f = (*x)->Extract(img, cv::Mat(), 0);
      ASSERT_TRUE(f.ok()) << "side " << side << ": " << f.status().ToString();
      EXPECT_EQ(f->descriptors.rows, static_cast<int>(f->keypoints.size()));
      EXPECT_GT(f->descriptor_size, 0);
    }
    auto flat = (*x)->Extract(cv::Mat(120, 160, CV_8UC1, cv::Scalar(128)), cv::Mat(), 0);
    ASSERT_TRUE(flat.ok());
    EXPECT_EQ(flat->keypoints.size(), 0u);
  }
}

TEST(FeatureExtractor, RejectsBadInputs) {
  auto x = FeatureExtractor::Create(Defaults(Algorithm::kOrb));
  ASSERT_TRUE(x.ok());
  EXPECT_FALSE((*x)->Extract(cv::Mat(), cv::Mat(), 0).ok());
  EXPECT_FALSE((*x)->Extract(cv::Mat(10, 10, CV_8UC3), cv::Mat(), 0).ok());
  EXPECT_FALSE((*x)->Extract(cv::Mat(40, 40, CV_8UC1), cv::Mat(20, 40, CV_8UC1), 0).ok());
  FeatureOptions bad = Defaults(Algorithm::kOrb);
  bad.orb.n_levels = 0;
  EXPECT_FALSE(FeatureExtractor::Create(bad).ok());
}

}  // namespace
}  // namespace nerfvins::cvfeatures
