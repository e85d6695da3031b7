// Unit tests of the map tool's pieces: SHA-256, transforms.json, map.yaml,
// keyframe poses + selection, and the command-line value parsers.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/testkit/testkit.h"
#include "tools/map/keyframe_selection.h"
#include "tools/map/map_yaml.h"
#include "tools/map/run_map.h"
#include "tools/map/sha256.h"
#include "tools/map/transforms_json.h"

namespace nerfvins::map {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

TEST(Sha256, FipsTestVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // Incremental updates across block boundaries give the same digest.
  const std::string msg(1000, 'x');
  for (size_t split : {1u, 55u, 56u, 63u, 64u, 65u, 500u}) {
    Sha256 s;
    s.Update(msg.data(), split);
    s.Update(msg.data() + split, msg.size() - split);
    EXPECT_EQ(s.HexDigest(), Sha256Hex(msg)) << split;
  }
  const std::string dir = testkit::MakeTempDir("sha");
  std::ofstream(dir + "/f.bin", std::ios::binary) << "abc";
  auto f = Sha256File(dir + "/f.bin");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, Sha256Hex("abc"));
  EXPECT_EQ(Sha256File(dir + "/missing").status().code(), StatusCode::kNotFound);
}

TEST(TransformsJson, PoseToOpenGlMatrixAndBackWithin1e9) {
  const std::string dir = testkit::MakeTempDir("transforms");
  TransformsJson t;
  t.camera = *Camera::Create(424, 240, 212.5, 213.25, 211.75, 119.5, DistortionModel::kRadtan,
                             Vec4(-0.3, 0.09, 1e-4, -3e-4));
  std::vector<SE3d> poses;
  for (int i = 0; i < 50; ++i) {
    const SE3d T(ExpQuat(Vec3(0.1 * i, -0.37 * i, 2.9 - 0.11 * i)),
                 Vec3(std::sin(0.3 * i) * 3.1, 1e-7 * i, -12.5 + 0.25 * i));
    poses.push_back(T);
    t.frames.push_back({i, "images/" + std::to_string(i) + ".png", 1'000'000'000'123LL + i, T});
  }
  t.bounds = SceneBounds{Vec3(-1, -2, -3), Vec3(4, 5, 6.5)};
  ASSERT_TRUE(WriteTransformsJson(dir + "/transforms.json", t).ok());
  auto r = ReadTransformsJson(dir + "/transforms.json");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->frames.size(), 50u);
  for (int i = 0; i < 50; ++i) {
    const SE3d& back = r->frames[i].T_map_cam;
    EXPECT_LT((back.p() - poses[i].p()).norm(), 1e-9);
    EXPECT_LT(back.q().angularDistance(poses[i].q()), 1e-9);
    EXPECT_EQ(r->frames[i].timestamp_ns, 1'000'000'000'123LL + i);
    EXPECT_EQ(r->frames[i].file_path, t.frames[i].file_path);
  }
  EXPECT_EQ(r->camera.params(), t.camera.params());
  EXPECT_EQ(r->camera.model(), DistortionModel::kRadtan);
  ASSERT_TRUE(r->bounds.has_value());
  EXPECT_EQ(r->bounds->max.z(), 6.5);

  // The convention itself: OpenGL -z is the OpenCV optical axis, OpenGL y is -y.
  nlohmann::json j;
  std::ifstream(dir + "/transforms.json") >> j;
  EXPECT_EQ(j["camera_model"], "OPENCV");
  EXPECT_EQ(j["w"], 424);
  EXPECT_DOUBLE_EQ(j["p2"].get<double>(), -3e-4);
  const auto& m = j["frames"][7]["transform_matrix"];
  const Mat3 R = poses[7].R();
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(m[k][0].get<double>(), R(k, 0), 1e-15);
    EXPECT_NEAR(m[k][1].get<double>(), -R(k, 1), 1e-15);
    EXPECT_NEAR(m[k][2].get<double>(), -R(k, 2), 1e-15);
    EXPECT_NEAR(m[k][3].get<double>(), poses[7].p()[k], 1e-15);
  }
  EXPECT_EQ(m[3][3].get<double>(), 1.0);

  // Fisheye and pinhole spell their own keys.
  t.camera = *Camera::Create(100, 80, 50, 50, 49.5, 39.5, DistortionModel::kEquidistant,
                             Vec4(0.1, 0.01, 0.001, 0.0001));
  ASSERT_TRUE(WriteTransformsJson(dir + "/fisheye.json", t).ok());
  auto fe = ReadTransformsJson(dir + "/fisheye.json");
  ASSERT_TRUE(fe.ok());
  EXPECT_EQ(fe->camera.model(), DistortionModel::kEquidistant);
  EXPECT_EQ(fe->camera.distortion()[3], 0.0001);
  EXPECT_FALSE(PoseFromGlMatrix(Mat4::Constant(2.0)).ok());
  EXPECT_EQ(ReadTransformsJson(dir + "/none.json").status().code(), StatusCode::kNotFound);
}

TEST(MapYaml, WriteReadAndMergeMetrics) {
  const std::string dir = testkit::MakeTempDir("map_yaml");
  fs::create_directories(dir + "/scene");
  std::ofstream(dir + "/scene/scene.yaml") << "format: x\n";
  MapYaml m;
  m.name = "ar_table_01";
  m.renderer_name = "mesh";
  m.renderer_version = "1.0.0";
  m.keyframe_count = 12;
  m.keyframe_source = "gt";
  m.keyframe_dataset = "/data/run";
  ASSERT_TRUE(
      MergeBuildMetrics("renderer: mesh\nmodel_file: scene/scene.yaml\nscene_triangles: 12000\n"
                        "psnr_heldout: 27.5\n",
                        dir, &m)
          .ok());
  EXPECT_EQ(m.model_file, "scene/scene.yaml");
  EXPECT_EQ(m.model_sha256, Sha256Hex("format: x\n"));
  EXPECT_EQ(m.build["scene_triangles"].as<int>(), 12000);
  EXPECT_FALSE(m.build["renderer"]);
  ASSERT_TRUE(WriteMapYaml(dir + "/map.yaml", m).ok());
  auto r = ReadMapYaml(dir + "/map.yaml");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->name, "ar_table_01");
  EXPECT_EQ(r->renderer_name, "mesh");
  EXPECT_EQ(r->renderer_version, "1.0.0");
  EXPECT_EQ(r->model_file, "scene/scene.yaml");
  EXPECT_EQ(r->model_sha256, m.model_sha256);
  EXPECT_EQ(r->keyframe_count, 12);
  EXPECT_EQ(r->keyframe_source, "gt");
  EXPECT_DOUBLE_EQ(r->frame_scale, 1.0);
  EXPECT_DOUBLE_EQ(r->build["psnr_heldout"].as<double>(), 27.5);

  // Metrics errors.
  MapYaml n;
  EXPECT_EQ(MergeBuildMetrics("model_file: /etc/passwd\n", dir, &n).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("model_file: ../x\n", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBuildMetrics("model_file: nope.bin\n", dir, &n).code(), StatusCode::kNotFound);
  EXPECT_EQ(MergeBuildMetrics("- a\n", dir, &n).code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(MergeBuildMetrics("", dir, &n).ok());

  // Reader errors name the key.
  std::ofstream(dir + "/bad.yaml")
      << "format: nerfvins-map\nversion: 1\nname: x\n"
         "renderer: {name: mesh, version: '1'}\nkeyframes: {count: 1}\n"
         "colour: red\n";
  auto bad = ReadMapYaml(dir + "/bad.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("colour: unknown key"), std::string::npos)
      << bad.status().message();
  std::ofstream(dir + "/v2.yaml") << "format: nerfvins-map\nversion: 2\nrenderer: {name: m}\n";
  EXPECT_NE(ReadMapYaml(dir + "/v2.yaml").status().message().find("version 2"), std::string::npos);
  std::ofstream(dir + "/other.yaml") << "format: something\nversion: 1\n";
  EXPECT_FALSE(ReadMapYaml(dir + "/other.yaml").ok());
}

std::vector<StampedSe3> Line(int n, int64_t dt_ns) {
  std::vector<StampedSe3> t;
  for (int i = 0; i < n; ++i)
    t.push_back({i * dt_ns, SE3d(ExpQuat(Vec3(0, 0, 0.01 * i)), Vec3(0.1 * i, 0, 0))});
  return t;
}

TEST(InterpolatePose, BracketsGapsAndEnds) {
  const std::vector<StampedSe3> t = Line(10, 100);
  auto p = InterpolatePose(t, 250, 1000);
  ASSERT_TRUE(p.has_value());
  EXPECT_NEAR(p->p().x(), 0.25, 1e-12);
  EXPECT_NEAR(LogQuat(p->q()).z(), 0.025, 1e-12);
  auto exact = InterpolatePose(t, 300, 1000);
  ASSERT_TRUE(exact.has_value());
  EXPECT_TRUE(exact->isApprox(t[3].T, 0.0));
  EXPECT_FALSE(InterpolatePose(t, -1, 1000).has_value());
  EXPECT_FALSE(InterpolatePose(t, 901, 1000).has_value());
  EXPECT_TRUE(InterpolatePose(t, 900, 1000).has_value());
  EXPECT_FALSE(InterpolatePose(t, 250, 99).has_value()) << "gap of 100 ns > 99";
  EXPECT_FALSE(InterpolatePose({}, 0, 10).has_value());
  // SortedUnique.
  std::vector<StampedSe3> shuffled = {t[3], t[1], t[1], t[2]};
  const auto s = SortedUnique(shuffled);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s[0].t_ns, 100);
  EXPECT_EQ(s[2].t_ns, 300);
}

TEST(SelectKeyframes, FixedThresholds) {
  // 1 cm per frame along x, no rotation.
  std::vector<SE3d> line;
  for (int i = 0; i <= 1000; ++i) line.push_back(SE3d::Translation(Vec3(0.01 * i, 0, 0)));
  const std::vector<int> k = SelectWithThresholds(line, 0.095, 1000.0);
  ASSERT_EQ(k.size(), 101u);  // every 10th frame (0.10 >= 0.095)
  for (size_t i = 0; i < k.size(); ++i) EXPECT_EQ(k[i], static_cast<int>(10 * i));
  // Rotation only (1 deg per frame).
  std::vector<SE3d> spin;
  for (int i = 0; i <= 90; ++i) spin.push_back(SE3d::Rotation(ExpQuat(Vec3(0, 0, i * kDeg))));
  EXPECT_EQ(SelectWithThresholds(spin, 1.0, 9.5).size(), 10u);  // 0, 10, ..., 90
  EXPECT_TRUE(SelectWithThresholds({}, 1, 1).empty());
}

TEST(SelectKeyframes, AdaptsToTheTargetAndSpreadsOverTheRun) {
  std::vector<SE3d> line;
  for (int i = 0; i <= 2000; ++i)
    line.push_back(SE3d(ExpQuat(Vec3(0, 0, 0.002 * i)), Vec3(0.005 * i, 0.0, 0.0)));
  KeyframeSelectionOptions o;
  o.target_count = 50;
  const KeyframeSelection s = SelectKeyframes(line, o);
  EXPECT_LE(static_cast<int>(s.indices.size()), 50);
  EXPECT_GE(static_cast<int>(s.indices.size()), 48);
  EXPECT_EQ(s.indices.front(), 0);
  EXPECT_GT(s.indices.back(), 1900) << "the whole run is covered";
  // Evenly spread: no gap longer than 2.5x the mean spacing.
  for (size_t i = 1; i < s.indices.size(); ++i)
    EXPECT_LT(s.indices[i] - s.indices[i - 1], 2.5 * 2000 / 50.0);
  // Thresholds keep the default 0.10 m : 10 deg ratio.
  EXPECT_NEAR(s.translation_m / s.rotation_deg, 0.01, 1e-12);

  // User minimums are floors: 0.5 m spacing on a straight 10 m line allows
  // 21 keyframes, even if 300 are wanted.
  std::vector<SE3d> straight;
  for (int i = 0; i <= 2000; ++i) straight.push_back(SE3d::Translation(Vec3(0.005 * i, 0, 0)));
  o.target_count = 300;
  o.min_translation_m = 0.5;
  const KeyframeSelection f = SelectKeyframes(straight, o);
  EXPECT_GE(f.indices.size(), 20u);  // 0.005 * i is not exact: 100 or 101 steps
  EXPECT_LE(f.indices.size(), 21u);
  EXPECT_DOUBLE_EQ(f.translation_m, 0.5);
  for (size_t i = 1; i < f.indices.size(); ++i)
    EXPECT_GE((straight[f.indices[i]].p() - straight[f.indices[i - 1]].p()).norm(), 0.5 - 1e-9);
  // ... and with a smaller target the spacing grows beyond the floor.
  o.target_count = 10;
  const KeyframeSelection g = SelectKeyframes(straight, o);
  EXPECT_LE(g.indices.size(), 10u);
  EXPECT_GE(g.indices.size(), 9u);
  EXPECT_GT(g.translation_m, 0.5);

  // Fewer frames than the target: all of them.
  KeyframeSelectionOptions all;
  all.target_count = 300;
  std::vector<SE3d> few(line.begin(), line.begin() + 40);
  EXPECT_EQ(SelectKeyframes(few, all).indices.size(), 40u);
  // A camera that never moves gives one keyframe once the target is exceeded.
  std::vector<SE3d> still(500, SE3d());
  EXPECT_EQ(SelectKeyframes(still, all).indices.size(), 1u);
  EXPECT_TRUE(SelectKeyframes({}, all).indices.empty());
  KeyframeSelectionOptions bad;
  bad.target_count = 0;
  EXPECT_FALSE(bad.Validate().ok());
}

TEST(ParseArgs, PoseResolutionAndCameraSize) {
  auto p = ParsePose("1 2 3 0 0 0 1");
  ASSERT_TRUE(p.ok());
  EXPECT_TRUE(p->isApprox(SE3d::Translation(Vec3(1, 2, 3)), 0.0));
  auto q = ParsePose("0.5, -1, 2e-1, 0.7071068, 0, 0, 0.7071068");
  ASSERT_TRUE(q.ok()) << q.status().ToString();
  EXPECT_NEAR(q->q().x(), std::sqrt(0.5), 1e-6);
  EXPECT_FALSE(ParsePose("1 2 3 0 0 0").ok());
  EXPECT_FALSE(ParsePose("1 2 3 0 0 0 2").ok());
  EXPECT_FALSE(ParsePose("1 2 x 0 0 0 1").ok());
  EXPECT_FALSE(ParsePose("1 2 3 0 0 0 1 5").ok());
  auto r = ParseResolution("424x240");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->first, 424);
  EXPECT_EQ(r->second, 240);
  EXPECT_FALSE(ParseResolution("424").ok());
  EXPECT_FALSE(ParseResolution("0x10").ok());
  EXPECT_FALSE(ParseResolution("10x10x").ok());
  const Camera c =
      *Camera::Create(640, 480, 400, 400, 319.5, 239.5, DistortionModel::kNone, Vec4::Zero());
  EXPECT_EQ(CameraForSize(c, 0, 0)->width(), 640);
  EXPECT_EQ(CameraForSize(c, 320, 0)->height(), 240);
  EXPECT_EQ(CameraForSize(c, 0, 120)->width(), 160);
  EXPECT_NEAR(CameraForSize(c, 320, 240)->cx(), 159.5, 1e-12);
  EXPECT_FALSE(CameraForSize(c, -1, 0).ok());
}

}  // namespace
}  // namespace nerfvins::map
