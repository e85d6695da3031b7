// Unit tests of the map tool's pieces: keyframe poses + selection and the
// command-line value parsers. (The map folder's files, SHA-256 included, are
// the SDK's: plugins/sdk/src/map_folder_test.cc.)
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "tests/testkit/testkit.h"
#include "tools/map/keyframe_selection.h"
#include "tools/map/run_map.h"

namespace nerfvins::map {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// The map tool reads map.yaml with the SDK's reader: the same message as
/// every other reader (plugins/sdk/src/map_folder_test.cc has the full list).
TEST(MapFolder, InfoAndRenderGiveTheSdkMessages) {
  const std::string dir = testkit::MakeTempDir("map_tool_yaml");
  std::ofstream(dir + "/map.yaml")
      << "format: nerfvins-map\nversion: 1\nrenderer: {name: keyframe}\ncolour: red\n";
  std::ostringstream out;
  auto info = RunMapInfo(dir, out);
  EXPECT_EQ(info.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(info.status().message(), dir + "/map.yaml: colour: unknown key");
  std::ofstream(dir + "/map.yaml", std::ios::trunc)
      << "format: nerfvins-map\nversion: 2\nrenderer: {name: keyframe}\n";
  MapRenderOptions r;
  r.map_dir = dir;
  r.out_path = dir + "/out.png";
  auto render = RunMapRender(r, out);
  EXPECT_EQ(render.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(render.status().message(),
            dir + "/map.yaml: version: 2 is not supported (this build reads map.yaml version 1)");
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
