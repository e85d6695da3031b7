#include "plugins/renderer_keyframe/keyframe_map.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "nerfvins/sdk/map_folder.h"
#include "plugins/renderer_keyframe/keyframe_options.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::keyframe {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

json MatrixJson(const Mat4& M) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return rows;
}

/// A map folder with `poses.size()` 40x30 keyframes (flat colour = index).
std::string WriteMap(const std::string& tag, const std::vector<SE3d>& poses, json extra = {}) {
  const std::string dir = testkit::MakeTempDir(tag);
  fs::create_directories(dir + "/images");
  json root = {{"camera_model", "OPENCV"},
               {"fl_x", 30.0},
               {"fl_y", 31.0},
               {"cx", 19.5},
               {"cy", 14.5},
               {"w", 40},
               {"h", 30},
               {"k1", -0.1},
               {"k2", 0.01},
               {"p1", 0.001},
               {"p2", -0.002},
               {"frames", json::array()}};
  for (size_t i = 0; i < poses.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "images/%06zu.png", i);
    cv::imwrite(dir + "/" + name,
                cv::Mat(30, 40, CV_8UC3, cv::Scalar(static_cast<double>(i), 0, 0)));
    root["frames"].push_back({{"file_path", name},
                              {"transform_matrix", MatrixJson(map::GlMatrixFromPose(poses[i]))},
                              {"timestamp_ns", static_cast<int64_t>(1000 + i)},
                              {"index", i}});
  }
  for (auto& [k, v] : extra.items()) root[k] = v;
  std::ofstream(dir + "/transforms.json") << root.dump(2);
  return dir;
}

std::vector<Keyframe> Keyframes(const std::vector<SE3d>& poses) {
  std::vector<Keyframe> k(poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    k[i].index = static_cast<int>(i);
    k[i].T_map_cam = poses[i];
  }
  return k;
}

TEST(SelectKeyframe, ScoreCombinesDistanceAndAxisAngle) {
  const double deg = 3.14159265358979323846 / 180.0;
  // 0: at the origin rotated 30 deg about y; 1: 0.4 m away, same axis as the query;
  // 2: 0.1 m away rotated 10 deg.
  const std::vector<Keyframe> k = Keyframes({SE3d(ExpQuat(Vec3(0, 30 * deg, 0)), Vec3::Zero()),
                                             SE3d(Quat::Identity(), Vec3(0.4, 0, 0)),
                                             SE3d(ExpQuat(Vec3(10 * deg, 0, 0)), Vec3(0, 0.1, 0))});
  const SE3d query;
  SelectionWeights w;  // 1 per metre, 1 per radian
  Selection s = SelectKeyframe(k, query, w);
  ASSERT_EQ(s.keyframe, 2);  // 0.1 + 0.1745 < 0.4 < 0.5236
  EXPECT_NEAR(s.distance_m, 0.1, 1e-12);
  EXPECT_NEAR(s.angle_rad, 10 * deg, 1e-9);
  EXPECT_NEAR(s.score, 0.1 + 10 * deg, 1e-9);
  w.rotation_weight = 0.0;  // distance only
  EXPECT_EQ(SelectKeyframe(k, query, w).keyframe, 0);
  w = SelectionWeights{};
  w.translation_weight = 0.0;  // angle only
  EXPECT_EQ(SelectKeyframe(k, query, w).keyframe, 1);
  // Roll about the optical axis does not count.
  const SE3d rolled(ExpQuat(Vec3(0, 0, 80 * deg)), Vec3(0.4, 0, 0));
  s = SelectKeyframe(k, rolled, SelectionWeights{});
  EXPECT_NEAR(s.angle_rad, SelectKeyframe(k, SE3d(Quat::Identity(), Vec3(0.4, 0, 0)), {}).angle_rad,
              1e-12);
  // Eligibility.
  w = SelectionWeights{};
  w.max_angle_deg = 5.0;
  EXPECT_EQ(SelectKeyframe(k, query, w).keyframe, 1);
  w.max_distance_m = 0.3;
  EXPECT_EQ(SelectKeyframe(k, query, w).keyframe, -1);
  const SE3d backwards(ExpQuat(Vec3(0, 180 * deg, 0)), Vec3::Zero());
  EXPECT_EQ(SelectKeyframe(k, backwards, SelectionWeights{}).keyframe, -1);
  // Ties go to the lower index.
  const std::vector<Keyframe> twins =
      Keyframes({SE3d(Quat::Identity(), Vec3(1, 0, 0)), SE3d(Quat::Identity(), Vec3(-1, 0, 0))});
  EXPECT_EQ(SelectKeyframe(twins, query, SelectionWeights{}).keyframe, 0);
}

TEST(LoadKeyframeMap, ReadsPosesCamerasAndImages) {
  const std::vector<SE3d> poses = {SE3d(ExpQuat(Vec3(0.1, 0.2, 0.3)), Vec3(1, 2, 3)),
                                   SE3d(ExpQuat(Vec3(-0.4, 0.0, 1.0)), Vec3(-1, 0.5, 2))};
  const std::string dir = WriteMap("kf_read", poses);
  auto m = LoadKeyframeMap(dir);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ASSERT_EQ(m->keyframes.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const Keyframe& k = m->keyframes[i];
    EXPECT_EQ(k.index, i);
    EXPECT_TRUE(k.T_map_cam.isApprox(poses[i], 1e-12));
    EXPECT_EQ(k.timestamp_ns, 1000 + i);
    EXPECT_EQ(k.camera.width(), 40);
    EXPECT_EQ(k.camera.model(), DistortionModel::kRadtan);
    EXPECT_DOUBLE_EQ(k.camera.fy(), 31.0);
    EXPECT_DOUBLE_EQ(k.camera.distortion()[3], -0.002);
    auto img = LoadKeyframeImage(k);
    ASSERT_TRUE(img.ok());
    EXPECT_EQ(img->type(), CV_8UC3);
    EXPECT_EQ(img->at<cv::Vec3b>(0, 0)[2], i) << "R,G,B order (the PNG's blue channel = index)";
  }
}

TEST(LoadKeyframeMap, PerFrameIntrinsicsAndFisheye) {
  const std::string dir = WriteMap(
      "kf_fisheye", {SE3d()}, {{"camera_model", "OPENCV_FISHEYE"}, {"k3", 0.003}, {"k4", -0.004}});
  auto m = LoadKeyframeMap(dir);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->keyframes[0].camera.model(), DistortionModel::kEquidistant);
  EXPECT_DOUBLE_EQ(m->keyframes[0].camera.distortion()[2], 0.003);
  // A per-frame fl_x overrides the top level.
  json root;
  std::ifstream(dir + "/transforms.json") >> root;
  root["frames"][0]["fl_x"] = 42.0;
  std::ofstream(dir + "/transforms.json") << root.dump();
  m = LoadKeyframeMap(dir);
  ASSERT_TRUE(m.ok());
  EXPECT_DOUBLE_EQ(m->keyframes[0].camera.fx(), 42.0);
}

TEST(LoadKeyframeMap, ErrorsNameTheFileAndKey) {
  EXPECT_EQ(LoadKeyframeMap("/nonexistent/kf/map").status().code(), StatusCode::kNotFound);
  const std::string empty = testkit::MakeTempDir("kf_empty");
  auto none = LoadKeyframeMap(empty);
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("transforms.json"), std::string::npos);

  const std::string dir = WriteMap("kf_errors", {SE3d(), SE3d()});
  json good;
  std::ifstream(dir + "/transforms.json") >> good;
  struct Case {
    std::function<void(json&)> edit;
    std::string raw;  // written instead of the JSON when non-empty
    std::string expect;
  };
  // The SDK's reader (plugins/sdk/src/map_folder_test.cc has every message);
  // here: they reach the renderer naming the file and the key path.
  const std::string file = dir + "/transforms.json";
  const std::vector<Case> cases = {
      {nullptr, "{ not json", file + ": invalid JSON"},
      {[](json& j) { j.erase("frames"); }, "",
       file + ": frames: missing (a list of the keyframes)"},
      {[](json& j) { j["frames"] = json::array(); }, "", file + ": frames: empty"},
      {[](json& j) { j["frames"][1]["transform_matrix"][0][0] = 3.0; }, "",
       file + ": frames[1]: transform_matrix: the rotation block is not orthonormal"},
      {[](json& j) {
         j["frames"][1]["transform_matrix"] = {1, 2, 3};
       },
       "", file + ": frames[1].transform_matrix: expected 4 rows of 4 numbers"},
      {[](json& j) { j["frames"][0]["file_path"] = "images/missing.png"; }, "",
       file + ": frames[0].file_path: image '" + dir + "/images/missing.png' not found"},
      {[](json& j) { j.erase("fl_x"); }, "", "needs w, h and fl_x"},
      {[](json& j) { j["fl_x"] = "thirty"; }, "", file + ": fl_x: expected a number"},
      {[](json& j) { j["camera_model"] = "EQUIRECTANGULAR"; }, "",
       file + ": camera_model: 'EQUIRECTANGULAR' is not supported"},
      {[](json& j) { j["fl_x"] = -3.0; }, "", file + ": camera.fx must be finite and > 0"},
      {[](json& j) { j["frames"][0]["timestamp_ns"] = 1.5; }, "",
       file + ": frames[0].timestamp_ns: expected an integer"},
  };
  for (const Case& c : cases) {
    if (!c.raw.empty()) {
      std::ofstream(dir + "/transforms.json") << c.raw;
    } else {
      json j = good;
      c.edit(j);
      std::ofstream(dir + "/transforms.json") << j.dump();
    }
    auto m = LoadKeyframeMap(dir);
    ASSERT_FALSE(m.ok()) << c.expect;
    EXPECT_NE(m.status().message().find(c.expect), std::string::npos)
        << "got: " << m.status().message() << "\nexpected: " << c.expect;
  }
  // An image whose size disagrees with its camera.
  std::ofstream(dir + "/transforms.json") << good.dump();
  cv::imwrite(dir + "/images/000001.png", cv::Mat(10, 10, CV_8UC3, cv::Scalar(1, 2, 3)));
  auto m = LoadKeyframeMap(dir);
  ASSERT_TRUE(m.ok());
  auto img = LoadKeyframeImage(m->keyframes[1]);
  EXPECT_EQ(img.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(img.status().message().find("is 10x10"), std::string::npos) << img.status().message();
}

TEST(KeyframeOptions, YamlKeysAndErrors) {
  KeyframeRendererOptions o;
  bool map_given = true;
  ASSERT_TRUE(ApplyOptionsYaml("translation_weight: 2\nrotation_weight: 0.5\nmax_angle_deg: 45\n"
                               "max_distance_m: 3\ncache_size: 4\npreload: true\n"
                               "interpolation: cubic\n",
                               &o, &map_given)
                  .ok());
  EXPECT_FALSE(map_given);
  EXPECT_DOUBLE_EQ(o.selection.translation_weight, 2.0);
  EXPECT_DOUBLE_EQ(o.selection.rotation_weight, 0.5);
  EXPECT_DOUBLE_EQ(o.selection.max_angle_deg, 45.0);
  EXPECT_DOUBLE_EQ(o.selection.max_distance_m, 3.0);
  EXPECT_EQ(o.cache_size, 4);
  EXPECT_TRUE(o.preload);
  EXPECT_EQ(o.interpolation, "cubic");
  ASSERT_TRUE(ApplyOptionsYaml("map_dir: /x\n", &o, &map_given).ok());
  EXPECT_TRUE(map_given);
  for (const auto& [yaml, expect] : std::vector<std::pair<std::string, std::string>>{
           {"max_angle_deg: 0\n", "keyframe.max_angle_deg must be in (0, 180]"},
           {"translation_weight: -1\n", "keyframe.translation_weight"},
           {"translation_weight: 0\nrotation_weight: 0\n", "must not both be 0"},
           {"cache_size: 0\n", "keyframe.cache_size"},
           {"interpolation: lanczos\n", "keyframe.interpolation"},
           {"max_angel_deg: 3\n", "keyframe.max_angel_deg: unknown key"},
           {"preload: sometimes\n", "keyframe.preload"},
           {"[1, 2]\n", "must be a YAML mapping"}}) {
    KeyframeRendererOptions p;
    const Status s = ApplyOptionsYaml(yaml, &p);
    ASSERT_FALSE(s.ok()) << yaml;
    EXPECT_NE(s.message().find(expect), std::string::npos) << s.message();
  }
}

}  // namespace
}  // namespace nerfvins::keyframe
