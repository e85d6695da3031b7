// The session opener: the one plugin rule (ChooseMapPlugins) and
// OpenSession with the test plugins (plugins/testing: renderer "stub",
// descriptor "testgrid").
#include "server/session/session_opener.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "tests/testkit/testkit.h"

namespace nerfvins::session {
namespace {

estimator::MapPipelineOptions Preset(const std::string& descriptor, const std::string& config) {
  estimator::MapPipelineOptions o;
  o.descriptor = descriptor;
  o.descriptor_config = config;
  return o;
}

MapSource Map(const std::string& renderer, const std::string& descriptor) {
  MapSource m;
  m.dir = "/maps/room";
  m.name = "room";
  m.renderer = renderer;
  m.descriptor = descriptor;
  return m;
}

TEST(ChooseMapPluginsTest, OverrideThenTheMapThenThePreset) {
  const estimator::MapPipelineOptions preset = Preset("akaze", "threshold: 0.002\n");
  // Nothing but the preset names a descriptor.
  Result<PluginChoice> c = ChooseMapPlugins(Map("mesh", ""), {}, preset);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->renderer, "mesh");
  EXPECT_EQ(c->descriptor, "akaze");
  EXPECT_EQ(c->descriptor_config, "threshold: 0.002\n");
  EXPECT_EQ(c->renderer_config, "");
  // The map's descriptor beats the preset's; the preset's config stays with its descriptor.
  c = ChooseMapPlugins(Map("mesh", "orb"), {}, preset);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->descriptor, "orb");
  EXPECT_EQ(c->descriptor_config, "");
  // An explicit override beats both, for the renderer and the descriptor.
  PluginOverrides o;
  o.renderer = "nerf";
  o.renderer_config = "steps: 64\n";
  o.descriptor = "sift";
  c = ChooseMapPlugins(Map("mesh", "orb"), o, preset);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->renderer, "nerf");
  EXPECT_EQ(c->renderer_config, "steps: 64\n");
  EXPECT_EQ(c->descriptor, "sift");
  EXPECT_EQ(c->descriptor_config, "");
  // Overriding with the preset's own descriptor keeps the preset's config.
  o.descriptor = "akaze";
  c = ChooseMapPlugins(Map("mesh", "orb"), o, preset);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->descriptor_config, "threshold: 0.002\n");
  // An explicit renderer config goes to the map's renderer when none is overridden.
  PluginOverrides only_config;
  only_config.renderer_config = "fail_every: 1\n";
  c = ChooseMapPlugins(Map("mesh", ""), only_config, preset);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->renderer, "mesh");
  EXPECT_EQ(c->renderer_config, "fail_every: 1\n");
}

TEST(ChooseMapPluginsTest, ErrorsNameTheMapOrThePath) {
  const estimator::MapPipelineOptions preset = Preset("orb", "");
  Result<PluginChoice> c = ChooseMapPlugins(Map("", ""), {}, preset);
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("map 'room'"), std::string::npos) << c.status().message();
  PluginOverrides o;
  o.descriptor = "/tmp/libnerfvins_descriptor_evil.so";
  EXPECT_TRUE(ChooseMapPlugins(Map("mesh", ""), o, preset).ok()) << "paths are fine by default";
  c = ChooseMapPlugins(Map("mesh", ""), o, preset, /*short_names_only=*/true);
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("short names"), std::string::npos);
  c = ChooseMapPlugins(Map("../mesh/x", ""), {}, preset, true);
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
}

// ---- OpenSession ---------------------------------------------------------------------

SessionRequest VioRequest() {
  SessionRequest r;
  auto cam =
      Camera::Create(160, 120, 120.0, 120.0, 79.5, 59.5, DistortionModel::kNone, Vec4::Zero());
  EXPECT_TRUE(cam.ok());
  r.calibration.camera = *cam;
  r.imu_noise = ImuNoise{1.7e-4, 2.0e-5, 2.0e-3, 3.0e-3, 200.0};
  return r;
}

PluginHost TestHost() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  o.use_default_dir = false;
  return PluginHost(o);
}

bool TestPluginsBuilt() {
  return std::filesystem::exists(testkit::PluginDir() + "/libnerfvins_renderer_stub.so") &&
         std::filesystem::exists(testkit::PluginDir() + "/libnerfvins_descriptor_testgrid.so");
}

TEST(OpenSessionTest, VioOnlyWithAGivenInitialState) {
  SessionRequest r = VioRequest();
  SessionInitialState init;
  init.t_imu_ns = 1'000'000;
  init.x.p_world_imu = Vec3(1, 2, 3);
  r.initial_state = init;
  Result<OpenedSession> s = OpenSession(r, TestHost());
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_NE(s->localizer, nullptr);
  EXPECT_FALSE(s->plugins.has_value());
  EXPECT_FALSE(s->localizer->has_map());
  EXPECT_TRUE(s->localizer->estimator().initialized());
  EXPECT_EQ(s->localizer->estimator().state().imu.p_world_imu, Vec3(1, 2, 3));
  EXPECT_EQ(s->localizer->map_stats().submitted, 0);
}

TEST(OpenSessionTest, ErrorsNameTheirOrigin) {
  SessionRequest r = VioRequest();
  SessionInitialState init;
  init.x.R_world_imu = 2.0 * Mat3::Identity();  // not a rotation
  init.origin = "open.initial_state";
  r.initial_state = init;
  Result<OpenedSession> s = OpenSession(r, TestHost());
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("open.initial_state"), std::string::npos)
      << s.status().message();
  r = VioRequest();
  r.options.estimator.state.max_clones = 1;
  s = OpenSession(r, TestHost());
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("state.max_clones"), std::string::npos)
      << s.status().message();
  r = VioRequest();
  r.calibration.camera = Camera();
  EXPECT_EQ(OpenSession(r, TestHost()).status().code(), StatusCode::kInvalidArgument);
}

TEST(OpenSessionTest, MapSessionLoadsThePluginsByTheRule) {
  if (!TestPluginsBuilt())
    GTEST_SKIP() << "SKIPPED: plugins/testing not built (target nerfvins_testing_plugins)";
  SessionRequest r = VioRequest();
  r.options.map.descriptor = "testgrid";
  r.options.map.descriptor_config = "step: 8\n";
  r.map = Map("stub", "");
  r.map->dir = testkit::MakeTempDir("opener_map");
  r.T_map_world = Sim3d(2.0, Quat::Identity(), Vec3(1, 0, 0));
  Result<OpenedSession> s = OpenSession(r, TestHost());
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_TRUE(s->plugins.has_value());
  EXPECT_EQ(s->plugins->renderer, "stub");
  EXPECT_EQ(s->plugins->descriptor, "testgrid");
  EXPECT_EQ(s->plugins->descriptor_config, "step: 8\n");
  EXPECT_TRUE(s->localizer->has_map());
  EXPECT_TRUE(s->localizer->map_aligned());
  ASSERT_TRUE(s->localizer->T_map_world().has_value());
  EXPECT_EQ(s->localizer->T_map_world()->scale(), 2.0);
  EXPECT_TRUE(s->localizer->estimator().map_update_enabled());

  // The preset's configuration reaches its descriptor (a bad one fails)...
  r.options.map.descriptor_config = "step: 0\n";
  s = OpenSession(r, TestHost());
  EXPECT_EQ(s.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("map 'room': descriptor 'testgrid'"), std::string::npos)
      << s.status().message();
  EXPECT_NE(s.status().message().find("step must be in"), std::string::npos);
  // ... and never another one: with the map's choice testgrid and the
  // preset's orb, orb's configuration is not handed to testgrid.
  r.options.map.descriptor = "orb";
  r.map->descriptor = "testgrid";
  s = OpenSession(r, TestHost());
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->plugins->descriptor, "testgrid");
  EXPECT_EQ(s->plugins->descriptor_config, "");
}

TEST(OpenSessionTest, UnknownPluginsAndDeferredAlignment) {
  if (!TestPluginsBuilt())
    GTEST_SKIP() << "SKIPPED: plugins/testing not built (target nerfvins_testing_plugins)";
  SessionRequest r = VioRequest();
  r.options.map.descriptor = "testgrid";
  r.map = Map("stub", "");
  r.map->dir = testkit::MakeTempDir("opener_map2");
  r.plugins.renderer = "no_such_renderer";
  r.T_map_world = Sim3d::Identity();
  Result<OpenedSession> s = OpenSession(r, TestHost());
  EXPECT_EQ(s.status().code(), StatusCode::kNotFound);
  EXPECT_NE(s.status().message().find("map 'room': renderer 'no_such_renderer'"), std::string::npos)
      << s.status().message();
  // Without T_map_world the map waits for its alignment.
  r.plugins.renderer.clear();
  r.T_map_world.reset();
  s = OpenSession(r, TestHost());
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(s->localizer->has_map());
  EXPECT_FALSE(s->localizer->map_aligned());
  EXPECT_FALSE(s->localizer->T_map_world().has_value());
  ASSERT_TRUE(s->localizer->AlignMap(Sim3d::Identity()).ok());
  EXPECT_TRUE(s->localizer->map_aligned());
  EXPECT_EQ(s->localizer->AlignMap(Sim3d::Identity()).code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace nerfvins::session
