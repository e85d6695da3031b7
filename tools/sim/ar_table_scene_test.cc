#include "tools/sim/ar_table_scene.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <set>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::sim {
namespace {
namespace fs = std::filesystem;

std::vector<std::vector<StampedPose>> ReadArTableTrajectories(const std::string& dir) {
  std::vector<std::vector<StampedPose>> out;
  for (int k = 1; k <= 4; ++k) {
    auto t = ReadTumTrajectory(dir + "/ar_table_0" + std::to_string(k) + ".txt");
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    if (t.ok()) out.push_back(std::move(t).value());
  }
  return out;
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

TEST(ArTableScene, OrbitCentreConstantMatchesTheTrajectories) {
  NV_REQUIRE_SHARED(traj_dir, "data/trajectories");
  NV_REQUIRE_SHARED(calib_path, "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  auto calib = ReadKalibrCamchain(calib_path);
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  const auto trajs = ReadArTableTrajectories(traj_dir);
  ASSERT_EQ(trajs.size(), 4u);
  auto c = OrbitCentreFromTrajectories(trajs, calib->T_imu_cam);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  std::printf("orbit centre from the optical axes: (%.4f, %.4f, %.4f)\n", c->x(), c->y(), c->z());
  EXPECT_LT(std::hypot(c->x() - kOrbitCentreX, c->y() - kOrbitCentreY), 0.10);
}

TEST(ArTableScene, RoomContainsEveryTrajectoryWithMargin) {
  NV_REQUIRE_SHARED(traj_dir, "data/trajectories");
  const Aabb room = ArTableRoom();
  EXPECT_NEAR(room.max.x() - room.min.x(), 7.0, 0.5);
  EXPECT_NEAR(room.max.y() - room.min.y(), 7.0, 0.5);
  EXPECT_NEAR(room.max.z() - room.min.z(), 3.0, 0.3);
  for (const auto& traj : ReadArTableTrajectories(traj_dir)) {
    for (const StampedPose& p : traj) {
      ASSERT_TRUE(room.Contains(p.T_world_body.p(), 1.0))
          << "pose at t = " << p.t_s
          << " is within 1 m of a wall: " << p.T_world_body.p().transpose();
    }
  }
}

TEST(ArTableScene, CamerasStayClearOfTheTableAndItsObjects) {
  NV_REQUIRE_SHARED(traj_dir, "data/trajectories");
  const auto trajs = ReadArTableTrajectories(traj_dir);
  for (SceneVariant v :
       {SceneVariant::kDefault, SceneVariant::kTableMoved, SceneVariant::kWhiteboard}) {
    const Scene scene = BuildArTableScene(v);
    double min_clearance = 1e9;
    std::string closest;
    for (const SceneMesh& m : scene.meshes) {
      if (m.name == "floor" || m.name == "ceiling" || m.name.rfind("wall_", 0) == 0 ||
          m.name.rfind("poster_", 0) == 0 || m.name.rfind("marker_", 0) == 0)
        continue;
      const Aabb b = m.WorldBounds();
      for (const auto& traj : trajs) {
        for (const StampedPose& p : traj) {
          const double d = b.Distance(p.T_world_body.p());
          if (d < min_clearance) {
            min_clearance = d;
            closest = m.name;
          }
        }
      }
    }
    std::printf("%s: min camera clearance %.3f m (to %s)\n", SceneVariantName(v), min_clearance,
                closest.c_str());
    EXPECT_GT(min_clearance, 0.2) << SceneVariantName(v) << ": " << closest;
  }
}

TEST(ArTableScene, VariantsDifferOnlyWhereTheyShould) {
  const Scene base = BuildArTableScene(SceneVariant::kDefault);
  const Scene wb = BuildArTableScene(SceneVariant::kWhiteboard);
  const Scene moved = BuildArTableScene(SceneVariant::kTableMoved);
  ASSERT_EQ(wb.meshes.size(), base.meshes.size() + 1);
  EXPECT_EQ(wb.meshes.back().name, "whiteboard");
  const Aabb board = wb.meshes.back().WorldBounds();
  EXPECT_NEAR(board.max.y() - board.min.y(), 1.5, 1e-9);
  EXPECT_NEAR(board.max.z() - board.min.z(), 1.0, 1e-9);
  EXPECT_TRUE(ArTableRoom().Contains(board.min) && ArTableRoom().Contains(board.max));
  ASSERT_EQ(moved.meshes.size(), base.meshes.size());
  int shifted = 0;
  for (size_t i = 0; i < base.meshes.size(); ++i) {
    const SceneMesh& a = base.meshes[i];
    const SceneMesh& b = moved.meshes[i];
    ASSERT_EQ(a.name, b.name);
    EXPECT_EQ(a.vertices, b.vertices);  // same OBJ, only the placement differs
    const Vec3 d = b.WorldBounds().min - a.WorldBounds().min;
    if (d.norm() > 0) {
      EXPECT_MATRIX_NEAR(d, kTableMovedShift, 1e-12);
      ++shifted;
    }
  }
  EXPECT_GE(shifted, 10);  // table top, surface, legs, objects, table markers
  EXPECT_NEAR(kTableMovedShift.norm(), 1.0, 0.1);
  // The table is centred on the orbit centre at table height in the default scene.
  for (const SceneMesh& m : base.meshes) {
    if (m.name != "table_surface") continue;
    const Aabb b = m.WorldBounds();
    EXPECT_NEAR(0.5 * (b.min.x() + b.max.x()), kOrbitCentreX, 1e-9);
    EXPECT_NEAR(0.5 * (b.min.y() + b.max.y()), kOrbitCentreY, 1e-9);
    EXPECT_NEAR(b.max.z(), kTableTopZ, 1e-9);
  }
  // Markers: table markers move with the table, the others stay.
  const auto ma = ArTableMarkers(SceneVariant::kDefault);
  const auto mb = ArTableMarkers(SceneVariant::kTableMoved);
  ASSERT_EQ(ma.size(), mb.size());
  for (size_t i = 0; i < ma.size(); ++i) {
    const bool on_table = ma[i].name.find("table") != std::string::npos;
    EXPECT_MATRIX_NEAR(mb[i].p_world - ma[i].p_world, on_table ? kTableMovedShift : Vec3::Zero(),
                       1e-12);
  }
}

TEST(ArTableScene, WritesAValidDeterministicSceneFolder) {
  const std::string a = testkit::MakeTempDir("scene_a");
  const std::string b = testkit::MakeTempDir("scene_b");
  ASSERT_TRUE(WriteArTableScene(a, SceneVariant::kWhiteboard).ok());
  ASSERT_TRUE(WriteArTableScene(b, SceneVariant::kWhiteboard).ok());

  // Byte-identical.
  std::set<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(a))
    if (e.is_regular_file()) files.insert(fs::relative(e.path(), a).string());
  ASSERT_GT(files.size(), 40u);
  for (const std::string& f : files) {
    ASSERT_TRUE(fs::exists(fs::path(b) / f)) << f;
    EXPECT_TRUE(ReadBytes(fs::path(a) / f) == ReadBytes(fs::path(b) / f)) << f << " differs";
  }

  // scene.yaml follows SCENE_FORMAT.md; every mesh's files exist and parse.
  const YAML::Node y = YAML::LoadFile(a + "/scene.yaml");
  EXPECT_EQ(y["format"].as<std::string>(), "nerfvins-mesh-scene");
  EXPECT_EQ(y["version"].as<int>(), 1);
  EXPECT_EQ(y["background_rgb"].size(), 3u);
  EXPECT_GT(y["lighting"]["ambient"].as<double>(), 0.0);
  const YAML::Node meshes = y["meshes"];
  ASSERT_TRUE(meshes.IsSequence());
  for (const YAML::Node& m : meshes) {
    const std::string name = m["name"].as<std::string>();
    for (const auto& kv : m) {
      const std::string key = kv.first.as<std::string>();
      EXPECT_TRUE(key == "name" || key == "obj" || key == "texture" || key == "texture_wrap" ||
                  key == "T_world_mesh")
          << name << ": unknown key " << key;
    }
    const fs::path obj = fs::path(a) / m["obj"].as<std::string>();
    const fs::path tex = fs::path(a) / m["texture"].as<std::string>();
    const cv::Mat img = cv::imread(tex.string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty()) << tex;
    EXPECT_EQ(img.type(), CV_8UC3) << tex;
    // OBJ: every face index refers to an existing v and vt.
    std::ifstream in(obj);
    ASSERT_TRUE(in.good()) << obj;
    std::string line;
    int nv = 0, nvt = 0, nf = 0;
    while (std::getline(in, line)) {
      if (line.rfind("v ", 0) == 0) ++nv;
      if (line.rfind("vt ", 0) == 0) ++nvt;
      if (line.rfind("f ", 0) == 0) {
        ++nf;
        int v[3], t[3];
        ASSERT_EQ(std::sscanf(line.c_str(), "f %d/%d %d/%d %d/%d", &v[0], &t[0], &v[1], &t[1],
                              &v[2], &t[2]),
                  6)
            << line;
        for (int k = 0; k < 3; ++k) {
          EXPECT_TRUE(v[k] >= 1 && v[k] <= nv) << obj << ": " << line;
          EXPECT_TRUE(t[k] >= 1 && t[k] <= nvt) << obj << ": " << line;
        }
      }
    }
    EXPECT_GT(nf, 0) << obj;
  }
}

TEST(ArTableScene, ParseVariantNames) {
  for (SceneVariant v :
       {SceneVariant::kDefault, SceneVariant::kWhiteboard, SceneVariant::kTableMoved}) {
    auto p = ParseSceneVariant(SceneVariantName(v));
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(*p, v);
  }
  auto bad = ParseSceneVariant("kitchen");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("kitchen"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::sim
