// The "nerf" plugin through its C ABI (dlopen, as the host loads it): the
// shared contract kit, then build_map / load_map / render specifics.
#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "plugins/renderer_nerf/synthetic_scene.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

namespace fs = std::filesystem;

std::string PluginPath() { return testkit::PluginDir() + "/libnerfvins_renderer_nerf.so"; }

// A few iterations are enough for the contract: speed and quality are tested
// in train_test.cc.
constexpr const char* kTinyBuild =
    "preset: demo\n"
    "threads: 2\n"
    "model: {grid: {levels: 4, log2_table_size: 12, max_resolution: 64}, hidden_width: 16}\n"
    "occupancy: {resolution: 32, warmup_iterations: 8, update_interval: 4}\n"
    "train: {iterations: 20, batch_samples: 4096, min_batch_rays: 64, holdout_every: 4, progress: "
    "false}\n";

class NerfPlugin : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    lib_ = dlopen(PluginPath().c_str(), RTLD_NOW | RTLD_LOCAL);
    ASSERT_NE(lib_, nullptr) << dlerror();
    auto entry = reinterpret_cast<nv_plugin_entry_v1_fn>(dlsym(lib_, NV_PLUGIN_ENTRY_V1));
    ASSERT_NE(entry, nullptr);
    info_.struct_size = sizeof(info_);
    ASSERT_EQ(entry(&info_), 0);
    vt_ = info_.renderer;
    // One small trained map shared by the tests.
    map_dir_ = new std::string(testkit::MakeTempDir("nerf_plugin_map"));
    SyntheticSceneOptions so;
    so.width = 32;
    so.height = 24;
    so.frames = 8;
    ASSERT_TRUE(WriteSyntheticMap(*map_dir_, so).ok());
    nv_build_request req{map_dir_->c_str(), nullptr, kTinyBuild, nullptr, nullptr};
    const char* metrics = nullptr;
    ASSERT_EQ(vt_->build_map(&req, &metrics), NV_OK) << vt_->last_error(nullptr);
    ASSERT_NE(metrics, nullptr);
    metrics_ = new std::string(metrics);
  }
  static void TearDownTestSuite() {
    delete map_dir_;
    delete metrics_;
  }

  static nv_camera Camera32x24() {
    nv_camera c{};
    c.width = 32;
    c.height = 24;
    c.fx = c.fy = 20;
    c.cx = 15.5;
    c.cy = 11.5;
    c.distortion_model = NV_DISTORTION_RADTAN;
    c.distortion[0] = -0.05;
    return c;
  }
  static nv_pose PoseOfFrame(int i) {
    SyntheticSceneOptions so;
    so.frames = 8;
    const SE3d T = SyntheticPose(so, i);
    return {T.q().x(), T.q().y(), T.q().z(), T.q().w(), T.p().x(), T.p().y(), T.p().z()};
  }

  static void* lib_;
  static nv_plugin_v1 info_;
  static const nv_renderer_vtable_v1* vt_;
  static std::string* map_dir_;
  static std::string* metrics_;
};
void* NerfPlugin::lib_ = nullptr;
nv_plugin_v1 NerfPlugin::info_{};
const nv_renderer_vtable_v1* NerfPlugin::vt_ = nullptr;
std::string* NerfPlugin::map_dir_ = nullptr;
std::string* NerfPlugin::metrics_ = nullptr;

TEST_F(NerfPlugin, KeepsTheAbiContract) {
  testkit::RendererContractOptions o;
  o.valid_config_yaml = "threads: 2\nrender: {min_transmittance: 0.01}\n";
  o.map_dir = *map_dir_;
  o.camera = Camera32x24();
  o.pose = PoseOfFrame(1);
  o.expects_depth = true;
  testkit::ExpectRendererContract(PluginPath(), "nerf", o);
}

TEST_F(NerfPlugin, Identity) {
  EXPECT_STREQ(info_.name, "nerf");
  EXPECT_EQ(info_.kind, NV_KIND_RENDERER);
  EXPECT_NE(vt_->build_map, nullptr);
}

TEST_F(NerfPlugin, BuildMapWritesModelAndMetrics) {
  EXPECT_TRUE(fs::exists(*map_dir_ + "/model.nvnerf"));
  for (const char* key :
       {"psnr_heldout:", "ssim_heldout:", "train_seconds:", "iterations: 20", "heldout_frames: 2"})
    EXPECT_NE(metrics_->find(key), std::string::npos) << key << " missing in\n" << *metrics_;
}

TEST_F(NerfPlugin, CreateWithBadYamlNamesTheKey) {
  void* h = reinterpret_cast<void*>(1);
  EXPECT_EQ(vt_->create("render: {min_transmittance: 2}", &h), NV_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(h, nullptr);
  EXPECT_NE(std::string(vt_->last_error(nullptr)).find("render.min_transmittance"),
            std::string::npos)
      << vt_->last_error(nullptr);
  EXPECT_EQ(vt_->create("model: {grid: {levls: 3}}", &h), NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(vt_->last_error(nullptr)).find("model.grid.levls: unknown key"),
            std::string::npos)
      << vt_->last_error(nullptr);
}

TEST_F(NerfPlugin, RenderBeforeLoadMapFails) {
  void* h = nullptr;
  ASSERT_EQ(vt_->create("", &h), NV_OK);
  const nv_pose pose = PoseOfFrame(0);
  const nv_camera cam = Camera32x24();
  nv_render_result out{};
  EXPECT_EQ(vt_->render(h, &pose, &cam, &out), NV_ERR_FAILED_PRECONDITION);
  EXPECT_NE(std::string(vt_->last_error(h)).find("load_map"), std::string::npos)
      << vt_->last_error(h);
  vt_->destroy(h);
}

TEST_F(NerfPlugin, RenderReturnsImageAndDepth) {
  void* h = nullptr;
  ASSERT_EQ(vt_->create("threads: 2", &h), NV_OK);
  ASSERT_EQ(vt_->load_map(h, map_dir_->c_str()), NV_OK) << vt_->last_error(h);
  const nv_pose pose = PoseOfFrame(3);
  nv_camera cam = Camera32x24();
  nv_render_result out{};
  ASSERT_EQ(vt_->render(h, &pose, &cam, &out), NV_OK) << vt_->last_error(h);
  EXPECT_EQ(out.width, 32);
  EXPECT_EQ(out.height, 24);
  ASSERT_NE(out.rgb, nullptr);
  ASSERT_NE(out.depth, nullptr);
  int with_depth = 0;
  for (int i = 0; i < 32 * 24; ++i) {
    EXPECT_TRUE(std::isfinite(out.depth[i]) && out.depth[i] >= 0.0f);
    with_depth += out.depth[i] > 0.0f;
  }
  EXPECT_GT(with_depth, 0);
  EXPECT_DOUBLE_EQ(out.T_map_rendered.tx, pose.tx);
  EXPECT_EQ(out.camera.width, 32);
  // Invalid cameras fail cleanly with a message naming the field.
  cam.fx = -1;
  EXPECT_EQ(vt_->render(h, &pose, &cam, &out), NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(vt_->last_error(h)).find("fx"), std::string::npos) << vt_->last_error(h);
  cam = Camera32x24();
  cam.width = 0;
  EXPECT_EQ(vt_->render(h, &pose, &cam, &out), NV_ERR_INVALID_ARGUMENT);
  cam = Camera32x24();
  cam.distortion_model = 7;
  EXPECT_EQ(vt_->render(h, &pose, &cam, &out), NV_ERR_INVALID_ARGUMENT);
  // Still usable afterwards.
  cam = Camera32x24();
  EXPECT_EQ(vt_->render(h, &pose, &cam, &out), NV_OK) << vt_->last_error(h);
  vt_->destroy(h);
}

TEST_F(NerfPlugin, LoadMapErrors) {
  void* h = nullptr;
  ASSERT_EQ(vt_->create("", &h), NV_OK);
  EXPECT_EQ(vt_->load_map(h, "/nonexistent/map"), NV_ERR_NOT_FOUND);
  const std::string dir = testkit::MakeTempDir("bad_models");
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_NOT_FOUND);  // no model file
  std::ifstream in(*map_dir_ + "/model.nvnerf", std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto write = [&](const std::vector<char>& b) {
    std::ofstream out(dir + "/model.nvnerf", std::ios::binary | std::ios::trunc);
    out.write(b.data(), b.size());
  };
  write(std::vector<char>(bytes.begin(), bytes.begin() + bytes.size() / 3));
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_DATA_LOSS);
  EXPECT_NE(std::string(vt_->last_error(h)).find("truncated"), std::string::npos)
      << vt_->last_error(h);
  std::vector<char> v2 = bytes;
  v2[8] = 2;
  write(v2);
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_FAILED_PRECONDITION);
  EXPECT_NE(std::string(vt_->last_error(h)).find("version 2"), std::string::npos)
      << vt_->last_error(h);
  // map.yaml naming another renderer.
  write(bytes);
  std::ofstream(dir + "/map.yaml") << "renderer: {name: mesh, version: \"1.0.0\"}\n";
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_FAILED_PRECONDITION);
  // map.yaml pointing at another model file name.
  fs::rename(dir + "/model.nvnerf", dir + "/other.nvnerf");
  std::ofstream(dir + "/map.yaml") << "renderer: {name: nerf}\nmodel_file: other.nvnerf\n";
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_OK) << vt_->last_error(h);
  // map.yaml is read by the SDK: an unknown key or another version gives the
  // same message as in the map tool and the server's catalog.
  std::ofstream(dir + "/map.yaml", std::ios::trunc)
      << "renderer: {name: nerf}\nmodel_file: other.nvnerf\ncolour: red\n";
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(std::string(vt_->last_error(h)), dir + "/map.yaml: colour: unknown key");
  std::ofstream(dir + "/map.yaml", std::ios::trunc)
      << "format: nerfvins-map\nversion: 2\nrenderer: {name: nerf}\n";
  EXPECT_EQ(vt_->load_map(h, dir.c_str()), NV_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(std::string(vt_->last_error(h)),
            dir + "/map.yaml: version: 2 is not supported (this build reads map.yaml version 1)");
  vt_->destroy(h);
}

TEST_F(NerfPlugin, BuildMapErrors) {
  const char* metrics = nullptr;
  const std::string empty = testkit::MakeTempDir("no_transforms");
  nv_build_request req{empty.c_str(), nullptr, kTinyBuild, nullptr, nullptr};
  EXPECT_EQ(vt_->build_map(&req, &metrics), NV_ERR_NOT_FOUND);
  EXPECT_NE(std::string(vt_->last_error(nullptr)).find("transforms.json"), std::string::npos);
  std::ofstream(empty + "/transforms.json") << "{ not json";
  EXPECT_EQ(vt_->build_map(&req, &metrics), NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(vt_->last_error(nullptr)).find("invalid JSON"), std::string::npos);
  req.map_dir = map_dir_->c_str();
  req.config_yaml = "train: {iterations: 0}";
  EXPECT_EQ(vt_->build_map(&req, &metrics), NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(vt_->last_error(nullptr)).find("train.iterations"), std::string::npos);
  EXPECT_EQ(vt_->build_map(nullptr, &metrics), NV_ERR_INVALID_ARGUMENT);
}

TEST_F(NerfPlugin, BuildMapCanBeCancelled) {
  const std::string dir = testkit::MakeTempDir("cancel");
  for (const auto& e : fs::directory_iterator(*map_dir_))
    fs::copy(e.path(), dir / e.path().filename(), fs::copy_options::recursive);
  fs::remove(dir + "/model.nvnerf");
  int calls = 0;
  auto cancel = [](void* user, double, const char*) -> int {
    return ++*static_cast<int*>(user) >= 2;
  };
  nv_build_request req{dir.c_str(), nullptr, kTinyBuild, cancel, &calls};
  const char* metrics = nullptr;
  EXPECT_EQ(vt_->build_map(&req, &metrics), NV_ERR_CANCELLED);
  EXPECT_FALSE(fs::exists(dir + "/model.nvnerf"));
}

}  // namespace
}  // namespace nerfvins::nerf
