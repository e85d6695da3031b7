// The map folder library (nerfvins/sdk/map_folder.h, map_images.h): map.yaml
// and transforms.json round trips and errors, keyframe images, the model
// checksum and its cache.
#include "nerfvins/sdk/map_folder.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "nerfvins/sdk/map_images.h"
#include "nerfvins/sdk/sha256.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::map {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

MapYaml FullMapYaml() {
  MapYaml m;
  m.name = "ar_table_01";
  m.renderer_name = "nerf";
  m.renderer_version = "1.0.0";
  m.model_file = "model.nvnerf";
  m.model_sha256 = Sha256Hex("model bytes");
  m.frame_scale = 1.0;
  m.keyframe_count = 12;
  m.keyframe_source = "gt";
  m.keyframe_dataset = "/data/run";
  m.build["psnr_heldout"] = 27.5;
  m.build["keyframe_selection"]["target_count"] = 300;
  return m;
}

// ---------------------------------------------------------------------------
// map.yaml
// ---------------------------------------------------------------------------

TEST(MapYaml, WritesTheDocumentedLayout) {
  // The exact text nerfvins-map build has always written (docs/MAP_FORMAT.md):
  // existing maps and maps written now are the same bytes.
  const std::string dir = testkit::MakeTempDir("map_yaml_layout");
  ASSERT_TRUE(WriteMapYaml(dir + "/map.yaml", FullMapYaml()).ok());
  EXPECT_EQ(ReadText(dir + "/map.yaml"),
            "format: nerfvins-map\n"
            "version: 1\n"
            "name: ar_table_01\n"
            "renderer: {name: nerf, version: \"1.0.0\"}\n"
            "model_file: model.nvnerf\n"
            "model_sha256: \"" +
                Sha256Hex("model bytes") +
                "\"\n"
                "frame:\n"
                "  convention: \"map = world of the mapping run; z up; metres\"\n"
                "  scale: 1\n"
                "keyframes:\n"
                "  count: 12\n"
                "  source: gt\n"
                "  dataset: /data/run\n"
                "build:\n"
                "  psnr_heldout: 27.5\n"
                "  keyframe_selection:\n"
                "    target_count: 300\n");
  // No model file: neither model key.
  MapYaml k = FullMapYaml();
  k.model_file.clear();
  k.model_sha256.clear();
  ASSERT_TRUE(WriteMapYaml(dir + "/keyframe.yaml", k).ok());
  EXPECT_FALSE(Contains(ReadText(dir + "/keyframe.yaml"), "model_"));
}

TEST(MapYaml, RoundTrip) {
  const std::string dir = testkit::MakeTempDir("map_yaml_rt");
  MapYaml m = FullMapYaml();
  m.description = "the AR table, mapped at noon";
  m.frame_scale = 0.25;
  m.frame_convention = "map = world of run 3";
  ASSERT_TRUE(WriteMapYaml(dir + "/map.yaml", m).ok());
  auto r = ReadMapYaml(dir + "/map.yaml");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->name, m.name);
  EXPECT_EQ(r->description, m.description);
  EXPECT_EQ(r->renderer_name, "nerf");
  EXPECT_EQ(r->renderer_version, "1.0.0");
  EXPECT_EQ(r->model_file, "model.nvnerf");
  EXPECT_EQ(r->model_sha256, m.model_sha256);
  EXPECT_EQ(r->frame_convention, m.frame_convention);
  EXPECT_DOUBLE_EQ(r->frame_scale, 0.25);
  EXPECT_EQ(r->keyframe_count, 12);
  EXPECT_EQ(r->keyframe_source, "gt");
  EXPECT_EQ(r->keyframe_dataset, "/data/run");
  EXPECT_DOUBLE_EQ(r->build["psnr_heldout"].as<double>(), 27.5);
  EXPECT_EQ(r->build["keyframe_selection"]["target_count"].as<int>(), 300);
  // Written again, the same bytes.
  ASSERT_TRUE(WriteMapYaml(dir + "/again.yaml", *r).ok());
  EXPECT_EQ(ReadText(dir + "/again.yaml"), ReadText(dir + "/map.yaml"));
}

TEST(MapYaml, OnlyTheRendererIsRequired) {
  const std::string dir = testkit::MakeTempDir("map_yaml_min");
  WriteText(dir + "/map.yaml", "renderer: {name: keyframe}\n");
  auto r = ReadMapYaml(dir + "/map.yaml");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->renderer_name, "keyframe");
  EXPECT_EQ(r->name, "");
  EXPECT_EQ(r->renderer_version, "");
  EXPECT_EQ(r->frame_convention, kFrameConvention);
  EXPECT_DOUBLE_EQ(r->frame_scale, 1.0);
  EXPECT_TRUE(r->build.IsMap());
  // Upper-case checksums are read as lower case.
  WriteText(dir + "/upper.yaml", "renderer: {name: nerf}\nmodel_file: m.bin\nmodel_sha256: " +
                                     std::string(64, 'A') + "\n");
  auto u = ReadMapYaml(dir + "/upper.yaml");
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_EQ(u->model_sha256, std::string(64, 'a'));
}

/// The message every reader of map.yaml gives for a file (tests elsewhere
/// check that the map tool, the server's catalog and the nerf renderer say the
/// same).
TEST(MapYaml, UnknownKeysAndVersionsNameTheFileAndKey) {
  const std::string dir = testkit::MakeTempDir("map_yaml_errors");
  struct Case {
    std::string text;
    std::string message;  // after "<path>: "
  };
  const std::string head = "format: nerfvins-map\nversion: 1\nrenderer: {name: nerf}\n";
  const std::vector<Case> cases = {
      {head + "colour: red\n", "colour: unknown key"},
      {"format: nerfvins-map\nversion: 1\nrenderer: {name: nerf, vresion: '1'}\n",
       "renderer.vresion: unknown key (did you mean 'version'?)"},
      {head + "frame: {scale: 1, units: m}\n", "frame.units: unknown key"},
      {head + "keyframes: {count: 3, sorce: gt}\n",
       "keyframes.sorce: unknown key (did you mean 'source'?)"},
      {"format: nerfvins-map\nversion: 2\nrenderer: {name: nerf}\nnew_key: 1\n",
       "version: 2 is not supported (this build reads map.yaml version 1)"},
      {"version: 0\n", "version: 0 is not supported (this build reads map.yaml version 1)"},
      {"format: nerfvins-map\nversion: 1.5\n", "version: expected an integer, found '1.5'"},
      {"format: colmap\nversion: 1\n", "format: expected 'nerfvins-map', got 'colmap'"},
      {"format: nerfvins-map\nname: x\n",
       "renderer.name: missing (the renderer plugin that serves this map)"},
      {head + "model_file: /etc/passwd\n",
       "model_file: '/etc/passwd' must be a path relative to the map folder"},
      {head + "model_file: ../other/model.bin\n",
       "model_file: '../other/model.bin' leaves the map folder"},
      {head + "model_file: m.bin\nmodel_sha256: abc\n",
       "model_sha256: expected 64 hexadecimal digits (a SHA-256), got 'abc'"},
      {head + "model_sha256: " + std::string(64, '0') + "\n",
       "model_sha256: given without model_file"},
      {head + "frame: {scale: 0}\n", "frame.scale: must be > 0 (metres per map unit), got 0"},
      {head + "keyframes: {count: -1}\n", "keyframes.count: must be >= 0, got -1"},
      {head + "build: [1, 2]\n", "build: expected a mapping (the build metrics)"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string path = dir + "/case" + std::to_string(i) + ".yaml";
    WriteText(path, cases[i].text);
    auto r = ReadMapYaml(path);
    ASSERT_FALSE(r.ok()) << cases[i].text;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
    EXPECT_EQ(r.status().message().rfind(path + ":", 0), 0u)
        << "the message starts with the file: " << r.status().message();
    if (!cases[i].message.empty()) {
      EXPECT_EQ(r.status().message(), path + ": " + cases[i].message) << cases[i].text;
    }
  }
  EXPECT_EQ(ReadMapYaml(dir + "/none.yaml").status().code(), StatusCode::kNotFound);
  WriteText(dir + "/list.yaml", "- a\n- b\n");
  EXPECT_TRUE(Contains(ReadMapYaml(dir + "/list.yaml").status().message(), "expected a mapping"));
}

TEST(MapYaml, MergeBuildMetrics) {
  const std::string dir = testkit::MakeTempDir("map_yaml_merge");
  fs::create_directories(dir + "/scene");
  WriteText(dir + "/scene/scene.yaml", "format: x\n");
  MapYaml m;
  m.renderer_name = "mesh";
  ASSERT_TRUE(
      MergeBuildMetrics("renderer: mesh\nmodel_file: ./scene/scene.yaml\nscene_triangles: 12000\n"
                        "psnr_heldout: 27.5\n",
                        dir, &m)
          .ok());
  EXPECT_EQ(m.model_file, "scene/scene.yaml");
  EXPECT_EQ(m.model_sha256, Sha256Hex("format: x\n"));
  EXPECT_EQ(m.build["scene_triangles"].as<int>(), 12000);
  EXPECT_FALSE(m.build["renderer"]);
  MapYaml n;
  EXPECT_EQ(MergeBuildMetrics("model_file: /etc/passwd\n", dir, &n).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("model_file: ../x\n", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("model_file: nope.bin\n", dir, &n).code(), StatusCode::kNotFound);
  EXPECT_EQ(MergeBuildMetrics("model_file: [a]\n", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("- a\n", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("{ not yaml", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(MergeBuildMetrics("", dir, &n).ok());
  EXPECT_TRUE(n.model_file.empty());
}

// ---------------------------------------------------------------------------
// transforms.json
// ---------------------------------------------------------------------------

Camera Radtan() {
  return *Camera::Create(424, 240, 212.5, 213.25, 211.75, 119.5, DistortionModel::kRadtan,
                         Vec4(-0.3, 0.09, 1e-4, -3e-4));
}

TransformsJson FiftyFrames() {
  TransformsJson t;
  t.camera = Radtan();
  for (int i = 0; i < 50; ++i) {
    const SE3d T(ExpQuat(Vec3(0.1 * i, -0.37 * i, 2.9 - 0.11 * i)),
                 Vec3(std::sin(0.3 * i) * 3.1, 1e-7 * i, -12.5 + 0.25 * i));
    t.frames.push_back({i, KeyframeImageName(i), 1'000'000'000'123LL + i, T, std::nullopt});
  }
  t.bounds = SceneBounds{Vec3(-1, -2, -3), Vec3(4, 5, 6.5)};
  return t;
}

TEST(TransformsJson, GlMatrixConvention) {
  // Identity T_map_cam (camera looks along +z_map, y down): OpenGL axes are
  // x right, y up, z backwards, so transform_matrix = diag(1, -1, -1, 1).
  EXPECT_MATRIX_NEAR(GlMatrixFromPose(SE3d()), Mat4(Vec4(1, -1, -1, 1).asDiagonal()), 0.0);
  const SE3d T(ExpQuat(Vec3(0.3, -1.2, 2.0)), Vec3(1.5, -2.0, 0.7));
  const Mat4 G = GlMatrixFromPose(T);
  // The OpenGL -z column is the OpenCV optical axis, the OpenGL y column is -y.
  EXPECT_MATRIX_NEAR(Vec3(-G.block<3, 1>(0, 2)), Vec3(T.R().col(2)), 1e-15);
  EXPECT_MATRIX_NEAR(Vec3(-G.block<3, 1>(0, 1)), Vec3(T.R().col(1)), 1e-15);
  auto back = PoseFromGlMatrix(G);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->isApprox(T, 1e-12));

  Mat4 bad = G;
  bad(0, 0) *= 1.01;
  EXPECT_TRUE(Contains(PoseFromGlMatrix(bad).status().message(), "not orthonormal with det +1"));
  bad = G;
  bad(3, 0) = 0.5;
  EXPECT_TRUE(Contains(PoseFromGlMatrix(bad).status().message(), "last row"));
  Mat4 mirror = G;
  mirror.col(0) *= -1.0;  // det -1
  EXPECT_FALSE(PoseFromGlMatrix(mirror).ok());
  EXPECT_FALSE(PoseFromGlMatrix(Mat4::Constant(2.0)).ok());
  bad = G;
  bad(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(PoseFromGlMatrix(bad).ok());
}

TEST(TransformsJson, RoundTripWithin1e9) {
  const std::string dir = testkit::MakeTempDir("transforms_rt");
  const TransformsJson t = FiftyFrames();
  ASSERT_TRUE(WriteTransformsJson(dir + "/transforms.json", t).ok());
  auto r = ReadTransformsJson(dir + "/transforms.json");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->frames.size(), 50u);
  for (int i = 0; i < 50; ++i) {
    const SE3d& back = r->frames[i].T_map_cam;
    EXPECT_LT((back.p() - t.frames[i].T_map_cam.p()).norm(), 1e-9);
    EXPECT_LT(back.q().angularDistance(t.frames[i].T_map_cam.q()), 1e-9);
    EXPECT_EQ(r->frames[i].timestamp_ns, 1'000'000'000'123LL + i);
    EXPECT_EQ(r->frames[i].file_path, t.frames[i].file_path);
    EXPECT_EQ(r->frames[i].index, i);
    EXPECT_FALSE(r->frames[i].camera.has_value()) << "no per-frame intrinsics written";
    EXPECT_EQ(r->CameraOf(i).params(), t.camera.params());
  }
  EXPECT_EQ(r->camera.params(), t.camera.params());
  EXPECT_EQ(r->camera.model(), DistortionModel::kRadtan);
  ASSERT_TRUE(r->bounds.has_value());
  EXPECT_EQ(r->bounds->max.z(), 6.5);
  EXPECT_EQ(r->bounds->min.y(), -2.0);
  // Written again from what was read and read back: the same poses (the
  // quaternion round trip moves the matrix by at most an ulp or two).
  ASSERT_TRUE(WriteTransformsJson(dir + "/again.json", *r).ok());
  auto again = ReadTransformsJson(dir + "/again.json");
  ASSERT_TRUE(again.ok());
  for (int i = 0; i < 50; ++i)
    EXPECT_MATRIX_NEAR(GlMatrixFromPose(again->frames[i].T_map_cam),
                       GlMatrixFromPose(r->frames[i].T_map_cam), 1e-15);
}

TEST(TransformsJson, WritesTheInstantNgpKeys) {
  const std::string dir = testkit::MakeTempDir("transforms_keys");
  TransformsJson t = FiftyFrames();
  ASSERT_TRUE(WriteTransformsJson(dir + "/transforms.json", t).ok());
  json j;
  std::ifstream(dir + "/transforms.json") >> j;
  EXPECT_EQ(j["camera_model"], "OPENCV");
  EXPECT_EQ(j["w"], 424);
  EXPECT_EQ(j["h"], 240);
  EXPECT_DOUBLE_EQ(j["fl_x"].get<double>(), 212.5);
  EXPECT_DOUBLE_EQ(j["fl_y"].get<double>(), 213.25);
  EXPECT_DOUBLE_EQ(j["p2"].get<double>(), -3e-4);
  EXPECT_FALSE(j.contains("k3"));
  const json& f = j["frames"][7];
  EXPECT_EQ(f["file_path"], "images/000007.png");
  EXPECT_EQ(f["index"], 7);
  EXPECT_EQ(f["timestamp_ns"], 1'000'000'000'130LL);
  const auto& m = f["transform_matrix"];
  const Mat3 R = t.frames[7].T_map_cam.R();
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(m[k][0].get<double>(), R(k, 0), 1e-15);
    EXPECT_NEAR(m[k][1].get<double>(), -R(k, 1), 1e-15);
    EXPECT_NEAR(m[k][2].get<double>(), -R(k, 2), 1e-15);
    EXPECT_NEAR(m[k][3].get<double>(), t.frames[7].T_map_cam.p()[k], 1e-15);
  }
  EXPECT_EQ(m[3][3].get<double>(), 1.0);
  EXPECT_EQ(j["nerfvins_scene_bounds"]["max"][2], 6.5);
  // Fisheye and pinhole spell their own keys.
  t.camera = *Camera::Create(100, 80, 50, 50, 49.5, 39.5, DistortionModel::kEquidistant,
                             Vec4(0.1, 0.01, 0.001, 0.0001));
  t.bounds.reset();
  ASSERT_TRUE(WriteTransformsJson(dir + "/fisheye.json", t).ok());
  std::ifstream(dir + "/fisheye.json") >> j;
  EXPECT_EQ(j["camera_model"], "OPENCV_FISHEYE");
  EXPECT_DOUBLE_EQ(j["k4"].get<double>(), 0.0001);
  EXPECT_FALSE(j.contains("p1"));
  EXPECT_FALSE(j.contains("nerfvins_scene_bounds"));
  auto fe = ReadTransformsJson(dir + "/fisheye.json");
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  EXPECT_EQ(fe->camera.model(), DistortionModel::kEquidistant);
  EXPECT_EQ(fe->camera.distortion()[3], 0.0001);
  t.camera = *Camera::Create(100, 80, 50, 50, 49.5, 39.5, DistortionModel::kNone, Vec4::Zero());
  ASSERT_TRUE(WriteTransformsJson(dir + "/pinhole.json", t).ok());
  std::ifstream(dir + "/pinhole.json") >> j;
  EXPECT_EQ(j["camera_model"], "PINHOLE");
  EXPECT_FALSE(j.contains("k1"));
}

TEST(TransformsJson, PerFrameIntrinsicsRoundTrip) {
  const std::string dir = testkit::MakeTempDir("transforms_per_frame");
  TransformsJson t = FiftyFrames();
  t.frames.resize(3);
  t.frames[1].camera = Radtan().Scaled(0.5);
  ASSERT_TRUE(WriteTransformsJson(dir + "/transforms.json", t).ok());
  auto r = ReadTransformsJson(dir + "/transforms.json");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->frames[0].camera.has_value());
  ASSERT_TRUE(r->frames[1].camera.has_value());
  EXPECT_EQ(r->frames[1].camera->params(), Radtan().Scaled(0.5).params());
  EXPECT_EQ(r->CameraOf(1).width(), 212);
  EXPECT_EQ(r->CameraOf(2).width(), 424);
}

TEST(TransformsJson, ReadsOtherToolsFiles) {
  const std::string dir = testkit::MakeTempDir("transforms_other");
  const json identity = {{1, 0, 0, 0}, {0, -1, 0, 0}, {0, 0, -1, 0}, {0, 0, 0, 1}};
  // nerfstudio-style: extra keys, no camera_model with OpenCV coefficients,
  // no cx / cy (the image centre), no index / timestamp.
  json a = {{"fl_x", 100.0}, {"w", 64},          {"h", 48},       {"k1", -0.1},
            {"k2", 0.02},    {"aabb_scale", 16}, {"scale", 0.33}, {"frames", json::array()}};
  a["frames"].push_back(
      {{"file_path", "./images/a.png"}, {"transform_matrix", identity}, {"colmap_im_id", 4}});
  WriteText(dir + "/a.json", a.dump());
  auto ra = ReadTransformsJson(dir + "/a.json");
  ASSERT_TRUE(ra.ok()) << ra.status().ToString();
  EXPECT_EQ(ra->camera.model(), DistortionModel::kRadtan);
  EXPECT_DOUBLE_EQ(ra->camera.fy(), 100.0);
  EXPECT_DOUBLE_EQ(ra->camera.cx(), 31.5);
  EXPECT_DOUBLE_EQ(ra->camera.cy(), 23.5);
  EXPECT_DOUBLE_EQ(ra->camera.distortion()[1], 0.02);
  EXPECT_EQ(ra->frames[0].index, 0);
  EXPECT_EQ(ra->frames[0].timestamp_ns, 0);
  EXPECT_TRUE(ra->frames[0].T_map_cam.isApprox(SE3d(), 1e-15));
  EXPECT_FALSE(ra->bounds.has_value());
  // Intrinsics only per frame (no top-level camera): each frame has its own,
  // and the map camera is the first frame's. SIMPLE_PINHOLE is a pinhole;
  // PINHOLE ignores distortion keys written as zeros.
  json b = {{"camera_model", "SIMPLE_PINHOLE"}, {"k1", 0.0}, {"frames", json::array()}};
  b["frames"].push_back({{"file_path", "x.png"},
                         {"transform_matrix", identity},
                         {"fl_x", 40.0},
                         {"cx", 10.0},
                         {"cy", 8.0},
                         {"w", 20},
                         {"h", 16}});
  b["frames"].push_back({{"file_path", "y.png"},
                         {"transform_matrix", identity},
                         {"fl_x", 80.0},
                         {"w", 40},
                         {"h", 32}});
  WriteText(dir + "/b.json", b.dump());
  auto rb = ReadTransformsJson(dir + "/b.json");
  ASSERT_TRUE(rb.ok()) << rb.status().ToString();
  EXPECT_EQ(rb->camera.model(), DistortionModel::kNone);
  EXPECT_EQ(rb->camera.width(), 20);
  ASSERT_TRUE(rb->frames[1].camera.has_value());
  EXPECT_EQ(rb->CameraOf(1).width(), 40);
  EXPECT_DOUBLE_EQ(rb->CameraOf(1).cx(), 19.5);
  // A per-frame key over the top level.
  a["frames"][0]["fl_x"] = 42.0;
  WriteText(dir + "/c.json", a.dump());
  auto rc = ReadTransformsJson(dir + "/c.json");
  ASSERT_TRUE(rc.ok()) << rc.status().ToString();
  EXPECT_DOUBLE_EQ(rc->CameraOf(0).fx(), 42.0);
  EXPECT_DOUBLE_EQ(rc->CameraOf(0).distortion()[0], -0.1) << "the rest from the top level";
  EXPECT_DOUBLE_EQ(rc->camera.fx(), 100.0);
}

TEST(TransformsJson, ErrorsNameTheFileAndKeyPath) {
  const std::string dir = testkit::MakeTempDir("transforms_errors");
  TransformsJson t = FiftyFrames();
  t.frames.resize(2);
  ASSERT_TRUE(WriteTransformsJson(dir + "/good.json", t).ok());
  json good;
  std::ifstream(dir + "/good.json") >> good;
  const std::string path = dir + "/transforms.json";
  struct Case {
    std::function<void(json&)> edit;
    std::string raw;      // written instead of the JSON when non-empty
    std::string message;  // after "<path>: "
  };
  const std::vector<Case> cases = {
      {nullptr, "{ not json", "invalid JSON"},
      {nullptr, "[1, 2]", "the root must be a JSON object"},
      {[](json& j) { j.erase("frames"); }, "", "frames: missing (a list of the keyframes)"},
      {[](json& j) { j["frames"] = json::array(); }, "",
       "frames: empty (a map has at least one keyframe)"},
      {[](json& j) { j["frames"][1] = 3; }, "", "frames[1]: expected an object"},
      {[](json& j) { j["frames"][1]["transform_matrix"][0][0] = 3.0; }, "",
       "frames[1]: transform_matrix: the rotation block is not orthonormal with det +1"},
      {[](json& j) { j["frames"][1]["transform_matrix"][3][0] = 0.5; }, "",
       "frames[1]: transform_matrix: the last row must be (0, 0, 0, 1)"},
      {[](json& j) {
         j["frames"][1]["transform_matrix"] = {1, 2, 3, 4};
       },
       "", "frames[1].transform_matrix[0]: expected 4 numbers"},
      {[](json& j) {
         j["frames"][1]["transform_matrix"] = {1, 2, 3};
       },
       "", "frames[1].transform_matrix: expected 4 rows of 4 numbers"},
      {[](json& j) { j["frames"][0]["transform_matrix"][2][1] = "x"; }, "",
       "frames[0].transform_matrix[2][1]: expected a number"},
      {[](json& j) { j["frames"][0].erase("transform_matrix"); }, "",
       "frames[0].transform_matrix: missing"},
      {[](json& j) { j["frames"][0].erase("file_path"); }, "",
       "frames[0].file_path: missing (a string: the image, relative to the map folder)"},
      {[](json& j) { j["frames"][0]["timestamp_ns"] = 1.5; }, "",
       "frames[0].timestamp_ns: expected an integer, found 1.5"},
      {[](json& j) { j["frames"][0]["index"] = "a"; }, "",
       "frames[0].index: expected an integer, found \"a\""},
      {[](json& j) { j.erase("fl_x"); }, "",
       "frames[0]: missing fl_x (the camera needs w, h and fl_x, at the top level or per frame)"},
      {[](json& j) { j["fl_x"] = "thirty"; }, "", "fl_x: expected a number, found \"thirty\""},
      {[](json& j) { j["frames"][1]["cy"] = nullptr; }, "",
       "frames[1].cy: expected a number, found null"},
      {[](json& j) { j["camera_model"] = "EQUIRECTANGULAR"; }, "",
       "camera_model: 'EQUIRECTANGULAR' is not supported (OPENCV, OPENCV_FISHEYE, PINHOLE, "
       "SIMPLE_PINHOLE)"},
      {[](json& j) { j["camera_model"] = 3; }, "", "camera_model: expected a string, found 3"},
      {[](json& j) { j["w"] = 10.5; }, "",
       "camera: w and h must be integers in [1, 16384], got "
       "10.5 x 240"},
      {[](json& j) { j["fl_x"] = -3.0; }, "", "camera.fx must be finite and > 0, got -3"},
      {[](json& j) { j["frames"][1]["fl_y"] = 0.0; }, "", "frames[1]: camera.fy must be"},
      {[](json& j) {
         j["nerfvins_scene_bounds"]["min"] = {1, 2};
       },
       "", "nerfvins_scene_bounds.min: expected a list of 3 numbers"},
      {[](json& j) { j["nerfvins_scene_bounds"]["max"][0] = -5.0; }, "",
       "nerfvins_scene_bounds: max must not be below min on any axis"},
      {[](json& j) { j["nerfvins_scene_bounds"] = 1; }, "",
       "nerfvins_scene_bounds: expected {\"min\": [x, y, z], \"max\": [...]}"},
  };
  for (const Case& c : cases) {
    if (!c.raw.empty()) {
      WriteText(path, c.raw);
    } else {
      json j = good;
      c.edit(j);
      WriteText(path, j.dump());
    }
    auto r = ReadTransformsJson(path);
    ASSERT_FALSE(r.ok()) << c.message;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
    EXPECT_EQ(r.status().message().rfind(path + ": " + c.message, 0), 0u)
        << "got:      " << r.status().message() << "\nexpected: " << path << ": " << c.message;
  }
  const auto missing = ReadTransformsJson(dir + "/none.json");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(missing.status().message(), dir + "/none.json: cannot open"));
}

// ---------------------------------------------------------------------------
// Keyframe images
// ---------------------------------------------------------------------------

TEST(KeyframeImages, NamesPathsAndExistence) {
  EXPECT_EQ(KeyframeImageName(0), "images/000000.png");
  EXPECT_EQ(KeyframeImageName(1234567), "images/1234567.png");
  EXPECT_EQ(ResolveMapPath("/maps/a", "images/000001.png"), "/maps/a/images/000001.png");
  EXPECT_EQ(ResolveMapPath("/maps/a/", "./images/../images/x.png"), "/maps/a/images/x.png");
  EXPECT_EQ(ResolveMapPath("/maps/a", "/elsewhere/x.png"), "/elsewhere/x.png");

  const std::string dir = testkit::MakeTempDir("kf_images");
  fs::create_directories(dir + "/images");
  TransformsJson t = FiftyFrames();
  t.frames.resize(3);
  for (int i = 0; i < 3; ++i) {
    cv::Mat bgr(240, 424, CV_8UC3, cv::Scalar(i, 100, 200));
    ASSERT_TRUE(WriteKeyframePng(dir + "/" + KeyframeImageName(i), bgr).ok());
  }
  EXPECT_TRUE(CheckKeyframeImages(dir, t).ok());
  fs::remove(dir + "/images/000002.png");
  const Status s = CheckKeyframeImages(dir, t);
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.message(), dir + "/transforms.json: frames[2].file_path: image '" + dir +
                             "/images/000002.png' not found");
}

TEST(KeyframeImages, ReadsRgbAndChecksTheSize) {
  const std::string dir = testkit::MakeTempDir("kf_rgb");
  const Camera cam =
      *Camera::Create(40, 30, 30, 30, 19.5, 14.5, DistortionModel::kNone, Vec4::Zero());
  cv::Mat bgr(30, 40, CV_8UC3, cv::Scalar(7, 8, 9));  // B, G, R
  ASSERT_TRUE(WriteKeyframePng(dir + "/a.png", bgr).ok());
  auto rgb = ReadKeyframeRgb(dir + "/a.png", cam, "frames[0]");
  ASSERT_TRUE(rgb.ok()) << rgb.status().ToString();
  EXPECT_EQ(rgb->type(), CV_8UC3);
  EXPECT_EQ(rgb->at<cv::Vec3b>(3, 4), cv::Vec3b(9, 8, 7)) << "R, G, B order";
  // Grey PNGs decode as three equal channels.
  ASSERT_TRUE(cv::imwrite(dir + "/g.png", cv::Mat(30, 40, CV_8UC1, cv::Scalar(77))));
  auto g = ReadKeyframeRgb(dir + "/g.png", cam, "frames[1]");
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->at<cv::Vec3b>(0, 0), cv::Vec3b(77, 77, 77));

  ASSERT_TRUE(cv::imwrite(dir + "/small.png", cv::Mat(10, 10, CV_8UC3, cv::Scalar(1, 2, 3))));
  auto small = ReadKeyframeRgb(dir + "/small.png", cam, "m/transforms.json: frames[3]");
  EXPECT_EQ(small.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(small.status().message(), "m/transforms.json: frames[3]: image '" + dir +
                                          "/small.png' is 10x10 but its camera in "
                                          "transforms.json is 40x30");
  WriteText(dir + "/broken.png", "not a png");
  auto broken = ReadKeyframeRgb(dir + "/broken.png", cam, "frames[4]");
  EXPECT_EQ(broken.status().code(), StatusCode::kDataLoss);
  EXPECT_TRUE(Contains(broken.status().message(), "frames[4]: cannot decode image"));
  EXPECT_EQ(ReadKeyframeRgb(dir + "/none.png", cam, "x").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(WriteKeyframePng(dir + "/no/such/dir/x.png", bgr).code(), StatusCode::kInternal);
}

// ---------------------------------------------------------------------------
// The model checksum
// ---------------------------------------------------------------------------

/// A map folder whose map.yaml names model.bin with its checksum.
std::string MapWithModel(const std::string& tag, const std::string& model_bytes) {
  const std::string dir = testkit::MakeTempDir(tag);
  WriteText(dir + "/model.bin", model_bytes);
  MapYaml m = FullMapYaml();
  m.model_file = "model.bin";
  m.model_sha256 = Sha256Hex(model_bytes);
  EXPECT_TRUE(WriteMapYaml(dir + "/map.yaml", m).ok());
  return dir;
}

/// Flips one byte of a file in place (same size) and moves its modification
/// time one second on, as a later write would.
void CorruptOneByte(const std::string& path, size_t offset) {
  const auto mtime = fs::last_write_time(path);
  std::fstream f(path, std::ios::in | std::ios::out | std::ios::binary);
  f.seekg(static_cast<std::streamoff>(offset));
  char c = 0;
  f.get(c);
  f.seekp(static_cast<std::streamoff>(offset));
  f.put(static_cast<char>(c ^ 0x5a));
  f.close();
  fs::last_write_time(path, mtime + std::chrono::seconds(1));
}

TEST(ModelChecksum, ACorruptedModelIsRefusedNamingTheFileAndBothDigests) {
  const std::string bytes(100000, 'm');
  const std::string dir = MapWithModel("checksum_corrupt", bytes);
  ModelChecksumCache cache;
  auto yaml = OpenMapFolder(dir, &cache);
  ASSERT_TRUE(yaml.ok()) << yaml.status().ToString();
  EXPECT_EQ(cache.files_hashed(), 1);

  CorruptOneByte(dir + "/model.bin", 4321);
  const std::string actual = *Sha256File(dir + "/model.bin");
  ASSERT_NE(actual, Sha256Hex(bytes));
  auto corrupt = OpenMapFolder(dir, &cache);
  ASSERT_FALSE(corrupt.ok());
  EXPECT_EQ(corrupt.status().code(), StatusCode::kDataLoss);
  const std::string& msg = corrupt.status().message();
  EXPECT_EQ(msg, "model file '" + dir + "/model.bin' does not match its checksum: map.yaml (" +
                     dir + "/map.yaml) gives model_sha256 " + Sha256Hex(bytes) +
                     ", the file's SHA-256 is " + actual +
                     " (the file was modified or is corrupt; rebuild the map with nerfvins-map "
                     "build)");
  EXPECT_EQ(cache.files_hashed(), 2) << "a changed file is hashed again";
  // The same answer from the cache, without reading the file again.
  EXPECT_EQ(VerifyModelChecksum(dir, *yaml, &cache).message(), msg);
  EXPECT_EQ(cache.files_hashed(), 2);
  // A fresh cache (another process) finds the same.
  ModelChecksumCache fresh;
  EXPECT_EQ(VerifyModelChecksum(dir, *yaml, &fresh).code(), StatusCode::kDataLoss);
}

TEST(ModelChecksum, HashedOncePerFileVersion) {
  const std::string dir = MapWithModel("checksum_cache", std::string(5000, 'x'));
  ModelChecksumCache cache;
  for (int session = 0; session < 5; ++session) ASSERT_TRUE(OpenMapFolder(dir, &cache).ok());
  EXPECT_EQ(cache.files_hashed(), 1) << "five sessions, one hash";
  // The same file through another spelling of its path.
  auto yaml = ReadMapYaml(dir + "/map.yaml");
  ASSERT_TRUE(yaml.ok());
  EXPECT_TRUE(VerifyModelChecksum(dir + "/./", *yaml, &cache).ok());
  EXPECT_EQ(cache.files_hashed(), 1);
  // Rewritten with the same content (new mtime): hashed again, still valid.
  const auto mtime = fs::last_write_time(dir + "/model.bin");
  fs::last_write_time(dir + "/model.bin", mtime + std::chrono::seconds(2));
  std::string actual;
  EXPECT_TRUE(
      cache.Verify(dir + "/model.bin", yaml->model_sha256, dir + "/map.yaml", &actual).ok());
  EXPECT_EQ(actual, yaml->model_sha256);
  EXPECT_EQ(cache.files_hashed(), 2);
  // A different size is a different version even with the same mtime.
  const auto now = fs::last_write_time(dir + "/model.bin");
  WriteText(dir + "/model.bin", std::string(5001, 'x'));
  fs::last_write_time(dir + "/model.bin", now);
  EXPECT_EQ(OpenMapFolder(dir, &cache).status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(cache.files_hashed(), 3);
}

TEST(ModelChecksum, MissingFilesAndMapsWithoutAModel) {
  const std::string dir = MapWithModel("checksum_missing", "abc");
  fs::remove(dir + "/model.bin");
  ModelChecksumCache cache;
  auto r = OpenMapFolder(dir, &cache);
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), dir + "/model.bin")) << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "map.yaml")) << r.status().message();
  // No model_file (the keyframe renderer) or no checksum: nothing to verify.
  MapYaml none = FullMapYaml();
  none.model_file.clear();
  none.model_sha256.clear();
  EXPECT_TRUE(VerifyModelChecksum(dir, none, &cache).ok());
  none.model_file = "model.bin";
  EXPECT_TRUE(VerifyModelChecksum(dir, none, &cache).ok());
  EXPECT_EQ(cache.files_hashed(), 0);
  // Not a map folder.
  const std::string empty = testkit::MakeTempDir("checksum_empty");
  auto no_yaml = OpenMapFolder(empty, &cache);
  EXPECT_EQ(no_yaml.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(no_yaml.status().message(), "has no map.yaml"));
  EXPECT_EQ(OpenMapFolder(empty + "/nope").status().code(), StatusCode::kNotFound);
  // A bad map.yaml is the reader's error.
  WriteText(empty + "/map.yaml", "renderer: {name: x}\ncolour: red\n");
  EXPECT_EQ(OpenMapFolder(empty, &cache).status().message(),
            empty + "/map.yaml: colour: unknown key");
}

}  // namespace
}  // namespace nerfvins::map
