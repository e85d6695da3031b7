#include "server/estimator/options.h"

#include <gtest/gtest.h>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

TEST(OptionsTest, DefaultsAreValid) { EXPECT_TRUE(EstimatorOptions().Validate().ok()); }

TEST(OptionsTest, PresetsLoad) {
  for (const char* name : {"ar_table", "euroc"}) {
    const std::string path = testkit::SourceDir() + "/config/estimator/" + name + ".yaml";
    auto o = LoadEstimatorOptions(path);
    ASSERT_TRUE(o.ok()) << o.status().ToString();
    EXPECT_EQ(o->state.max_clones, 11);
  }
  auto euroc = LoadEstimatorOptions(testkit::SourceDir() + "/config/estimator/euroc.yaml");
  ASSERT_TRUE(euroc.ok());
  EXPECT_TRUE(euroc->zupt.enabled);
  EXPECT_FALSE(euroc->initializer.require_jerk);
  EXPECT_EQ(euroc->tracker.window_size, 21);
}

TEST(OptionsTest, KeysMapOneToOne) {
  auto o = LoadEstimatorOptionsFromString(
      "state: {max_clones: 8, fej: false}\n"
      "msckf: {chi2_multiplier: 2.5, triangulation: {max_depth: 12}}\n"
      "tracker: {num_features: 150, histogram: clahe}\n"
      "slam: {max_features: 0}\n"
      "zupt: {enabled: true}\n");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->state.max_clones, 8);
  EXPECT_FALSE(o->state.fej);
  EXPECT_DOUBLE_EQ(o->msckf.chi2_multiplier, 2.5);
  EXPECT_DOUBLE_EQ(o->msckf.triangulation.max_depth, 12.0);
  EXPECT_EQ(o->tracker.num_features, 150);
  EXPECT_EQ(o->tracker.histogram, "clahe");
  EXPECT_EQ(o->slam.max_features, 0);
  EXPECT_TRUE(o->zupt.enabled);
  // Untouched keys keep their defaults.
  EXPECT_EQ(o->initializer.window_s, InitializerOptions().window_s);
}

TEST(OptionsTest, ErrorsNameTheKeyPath) {
  auto unknown =
      LoadEstimatorOptionsFromString("msckf:\n  triangulation:\n    max_dept: 3\n", "x.yaml");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("msckf.triangulation.max_dept"), std::string::npos)
      << unknown.status().message();
  EXPECT_NE(unknown.status().message().find("x.yaml"), std::string::npos);
  auto type = LoadEstimatorOptionsFromString("state: {max_clones: eleven}\n");
  ASSERT_FALSE(type.ok());
  EXPECT_NE(type.status().message().find("state.max_clones"), std::string::npos);
  auto range = LoadEstimatorOptionsFromString("slam: {pixel_sigma: -1}\n");
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.status().message().find("slam.pixel_sigma must be in (0, 1000]"),
            std::string::npos)
      << range.status().message();
  auto mode = LoadEstimatorOptionsFromString("state: {measurement_jacobians: magic}\n");
  ASSERT_FALSE(mode.ok());
  EXPECT_NE(mode.status().message().find("state.measurement_jacobians"), std::string::npos);
  auto top = LoadEstimatorOptionsFromString("trackr: {}\n");
  EXPECT_FALSE(top.ok());
  EXPECT_FALSE(LoadEstimatorOptions("/nonexistent/estimator.yaml").ok());
}

TEST(OptionsTest, YamlRoundTrip) {
  EstimatorOptions o;
  o.state.max_clones = 9;
  o.tracker.histogram = "none";
  o.zupt.noise_multiplier = 7.5;
  o.msckf.triangulation.min_parallax_deg = 0.25;
  auto back = LoadEstimatorOptionsFromString(EstimatorOptionsToYaml(o));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(EstimatorOptionsToYaml(*back), EstimatorOptionsToYaml(o));
  EXPECT_EQ(back->state.max_clones, 9);
  EXPECT_EQ(back->tracker.histogram, "none");
}

}  // namespace
}  // namespace nerfvins::estimator
