#include "plugins/renderer_nerf/nerf_options.h"

#include <gtest/gtest.h>

namespace nerfvins::nerf {
namespace {

NerfOptions Base() { return *PresetOptions("default"); }

TEST(NerfOptions, PresetsAreValid) {
  for (const char* p : {"demo", "default", "quality"}) {
    auto o = PresetOptions(p);
    ASSERT_TRUE(o.ok()) << p;
    EXPECT_TRUE(o->Validate().ok()) << p << ": " << o->Validate().ToString();
  }
  EXPECT_FALSE(PresetOptions("turbo").ok());
}

TEST(NerfOptions, ParsesNestedKeysOverPreset) {
  auto o = ParseNerfOptions(
      "preset: demo\ntrain: {iterations: 77}\nmodel: {grid: {levels: 8}}\n"
      "render: {background: [1, 1, 1]}\nthreads: 1\n",
      Base());
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->preset, "demo");
  EXPECT_EQ(o->train.iterations, 77);
  EXPECT_EQ(o->model.grid.levels, 8);
  EXPECT_EQ(o->model.grid.log2_table_size, PresetOptions("demo")->model.grid.log2_table_size);
  EXPECT_EQ(o->render.background[1], 1.0);
  EXPECT_EQ(o->threads, 1);
  // Empty keeps the base.
  auto e = ParseNerfOptions("", Base());
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->train.iterations, Base().train.iterations);
}

void ExpectError(const std::string& yaml, const std::string& fragment) {
  auto o = ParseNerfOptions(yaml, Base());
  ASSERT_FALSE(o.ok()) << yaml;
  EXPECT_EQ(o.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(o.status().message().find(fragment), std::string::npos)
      << "yaml: " << yaml << "\nmessage: " << o.status().message();
}

TEST(NerfOptions, ErrorsNameTheKey) {
  ExpectError("train: {iterations: -3}", "train.iterations");
  ExpectError("train: {iteration: 3}", "train.iteration: unknown key (did you mean 'iterations'?)");
  ExpectError("model: {grid: {features_per_level: 3}}", "model.grid.features_per_level");
  ExpectError("model: {grid: {levels: many}}", "model.grid.levels");
  ExpectError("render: {background: [1, 2]}", "render.background");
  ExpectError("render: {depth_mode: mean}", "render.depth_mode");
  ExpectError("scene: {space: sphere}", "scene.space");
  ExpectError("scene: {space: ndc}", "scene.ndc_near");
  ExpectError("scene: {bounds_min: [0, 0, 0], bounds_max: [1, -1, 1]}", "scene.bounds_max[1]");
  ExpectError("occupancy: {resolution: 100}", "occupancy.resolution");
  ExpectError("preset: fast", "preset");
  ExpectError("bogus: 1", "bogus: unknown key");
  ExpectError("train: [1, 2]", "train");
  ExpectError("train: {iterations: 1", "YAML parse error");
}

TEST(NerfOptions, ModelYamlRoundTrip) {
  ModelOptions m;
  m.grid.levels = 12;
  m.hidden_width = 32;
  m.color_hidden_layers = 3;
  MarchOptions mo;
  mo.steps_per_diagonal = 333;
  mo.cone_angle = 0.004;
  ModelOptions m2;
  MarchOptions mo2;
  ASSERT_TRUE(ParseModelOptionsYaml(ModelOptionsToYaml(m, mo), &m2, &mo2).ok());
  EXPECT_EQ(m2.grid.levels, 12);
  EXPECT_EQ(m2.hidden_width, 32);
  EXPECT_EQ(m2.color_hidden_layers, 3);
  EXPECT_EQ(mo2.steps_per_diagonal, 333);
  EXPECT_DOUBLE_EQ(mo2.cone_angle, 0.004);
}

}  // namespace
}  // namespace nerfvins::nerf
