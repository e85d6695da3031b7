// The server's map catalog: map.yaml through the SDK's reader (the same
// messages as the map tool and the renderers) and the model checksum, verified
// once per model file version when a session opens a map.
#include "server/service/map_catalog.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include "nerfvins/sdk/sha256.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::service {
namespace {

namespace fs = std::filesystem;

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

/// maps/room: a nerf map with a model file and its checksum; maps/hall_folder:
/// the minimal map.yaml (renderer only, named by its folder).
std::string MakeMaps(const std::string& model_bytes) {
  const std::string maps = testkit::MakeTempDir("catalog");
  fs::create_directories(maps + "/room");
  WriteText(maps + "/room/model.nvnerf", model_bytes);
  map::MapYaml room;
  room.name = "room";
  room.description = "the AR table";
  room.renderer_name = "nerf";
  room.renderer_version = "1.0.0";
  room.model_file = "model.nvnerf";
  room.model_sha256 = Sha256Hex(model_bytes);
  room.frame_scale = 0.5;
  room.keyframe_count = 42;
  EXPECT_TRUE(map::WriteMapYaml(maps + "/room/map.yaml", room).ok());
  fs::create_directories(maps + "/hall_folder");
  WriteText(maps + "/hall_folder/map.yaml", "format: nerfvins-map\nrenderer: {name: keyframe}\n");
  return maps;
}

MapCatalog Catalog(const std::string& dir) {
  MapOptions o;
  o.dir = dir;
  return MapCatalog(o, "orb");
}

TEST(MapCatalog, ListsTheMapsOfTheFolder) {
  const std::string maps = MakeMaps("weights");
  const MapCatalog catalog = Catalog(maps);
  const MapScan scan = catalog.Scan();
  EXPECT_TRUE(scan.problems.empty());
  ASSERT_EQ(scan.maps.size(), 2u);
  EXPECT_EQ(scan.maps[0].id, "hall_folder");
  EXPECT_EQ(scan.maps[0].renderer, "keyframe");
  EXPECT_EQ(scan.maps[0].descriptor, "orb");
  const MapEntry& room = scan.maps[1];
  EXPECT_EQ(room.id, "room");
  EXPECT_EQ(room.dir, fs::absolute(maps + "/room").lexically_normal().string());
  EXPECT_EQ(room.renderer, "nerf");
  EXPECT_EQ(room.renderer_version, "1.0.0");
  EXPECT_EQ(room.num_keyframes, 42);
  EXPECT_EQ(room.description, "the AR table");
  EXPECT_DOUBLE_EQ(room.scale, 0.5);
  EXPECT_EQ(room.yaml.model_file, "model.nvnerf");
  EXPECT_EQ(catalog.checksums().files_hashed(), 0) << "listing maps hashes nothing";
}

TEST(MapCatalog, SkipsBadMapYamlWithTheReadersMessage) {
  const std::string maps = MakeMaps("weights");
  fs::create_directories(maps + "/typo");
  WriteText(maps + "/typo/map.yaml",
            "format: nerfvins-map\nversion: 1\nrenderer: {name: nerf}\n"
            "colour: red\n");
  fs::create_directories(maps + "/future");
  WriteText(maps + "/future/map.yaml",
            "format: nerfvins-map\nversion: 2\nrenderer: {name: nerf}\n");
  const MapScan scan = Catalog(maps).Scan();
  ASSERT_EQ(scan.maps.size(), 2u);
  ASSERT_EQ(scan.problems.size(), 2u);
  // The same message as map::ReadMapYaml gives to the map tool and the renderers.
  EXPECT_EQ(scan.problems[0], "skipped map folder " + maps + "/future: " + maps +
                                  "/future/map.yaml: version: 2 is not supported (this build "
                                  "reads map.yaml version 1)");
  EXPECT_EQ(scan.problems[1], "skipped map folder " + maps + "/typo: " + maps +
                                  "/typo/map.yaml: colour: unknown key");
  EXPECT_EQ(ReadMapEntry(maps + "/typo").status().message(),
            maps + "/typo/map.yaml: colour: unknown key");
}

TEST(MapCatalog, FindVerifiesTheModelOncePerFileVersion) {
  const std::string bytes(200000, 'w');
  const std::string maps = MakeMaps(bytes);
  const MapCatalog catalog = Catalog(maps);
  for (int session = 0; session < 4; ++session) {
    Result<MapEntry> e = catalog.Find("room");
    ASSERT_TRUE(e.ok()) << e.status().ToString();
  }
  EXPECT_EQ(catalog.checksums().files_hashed(), 1) << "four sessions, one hash";
  ASSERT_TRUE(catalog.Find("hall_folder").ok()) << "a map without a model file";
  EXPECT_EQ(catalog.checksums().files_hashed(), 1);

  // A corrupted model (same size, one byte changed, a later mtime) is refused.
  const std::string model = maps + "/room/model.nvnerf";
  const auto mtime = fs::last_write_time(model);
  std::string corrupt = bytes;
  corrupt[1234] = 'X';
  WriteText(model, corrupt);
  fs::last_write_time(model, mtime + std::chrono::seconds(1));
  Result<MapEntry> bad = catalog.Find("room");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kDataLoss);
  const std::string& msg = bad.status().message();
  EXPECT_EQ(msg.rfind("map 'room': model file '" + fs::absolute(model).lexically_normal().string() +
                          "' does not match its checksum",
                      0),
            0u)
      << msg;
  EXPECT_NE(msg.find("model_sha256 " + Sha256Hex(bytes)), std::string::npos) << msg;
  EXPECT_NE(msg.find("the file's SHA-256 is " + Sha256Hex(corrupt)), std::string::npos) << msg;
  EXPECT_EQ(catalog.checksums().files_hashed(), 2);
  EXPECT_EQ(catalog.Find("room").status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(catalog.checksums().files_hashed(), 2) << "the mismatch is remembered too";

  // Repaired: found again.
  WriteText(model, bytes);
  fs::last_write_time(model, mtime + std::chrono::seconds(2));
  EXPECT_TRUE(catalog.Find("room").ok());
  EXPECT_EQ(catalog.checksums().files_hashed(), 3);
  // Missing: NOT_FOUND naming the file.
  fs::remove(model);
  Result<MapEntry> gone = catalog.Find("room");
  EXPECT_EQ(gone.status().code(), StatusCode::kNotFound);
  EXPECT_NE(gone.status().message().find("model.nvnerf"), std::string::npos);
  EXPECT_EQ(catalog.Find("cellar").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace nerfvins::service
