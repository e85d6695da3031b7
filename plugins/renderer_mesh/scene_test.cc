#include "plugins/renderer_mesh/scene.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "plugins/renderer_mesh/test_scene.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::mesh {
namespace {

namespace ts = test_scene;
namespace fs = std::filesystem;

ts::Spec TwoMeshSpec() {
  ts::Spec spec;
  spec.ambient = 0.4;
  spec.diffuse = 0.6;
  spec.direction_to_light = Vec3(0, 0, 2);  // normalized on load
  spec.background_rgb = {10, 20, 30};
  ts::Mesh floor = ts::Quad("floor", Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), 2, 1);
  floor.texture = ts::NoiseTexture(64, 32, 1);
  spec.meshes.push_back(floor);
  ts::Mesh wall = ts::Quad("wall", Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 1));
  wall.color_rgb = {100, 150, 200};
  wall.has_pose = true;
  wall.T_world_mesh = SE3d(Quat::Identity(), Vec3(0, 5, 0));
  spec.meshes.push_back(wall);
  return spec;
}

/// Writes the two-mesh scene, then replaces `from` by `to` in scene.yaml.
std::string WriteEdited(const std::string& tag, const std::string& from, const std::string& to) {
  const std::string dir = testkit::MakeTempDir(tag);
  EXPECT_TRUE(ts::WriteScene(dir, TwoMeshSpec()).ok());
  if (!from.empty()) {
    std::ifstream in(dir + "/scene.yaml");
    std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t pos = s.find(from);
    EXPECT_NE(pos, std::string::npos) << "'" << from << "' not in scene.yaml:\n" << s;
    if (pos != std::string::npos) s.replace(pos, from.size(), to);
    std::ofstream(dir + "/scene.yaml") << s;
  }
  return dir;
}

TEST(Scene, LoadsMeshesPosesTexturesAndLighting) {
  const std::string dir = WriteEdited("ok", "", "");
  Result<std::shared_ptr<const Scene>> r = LoadScene(dir);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const Scene& s = **r;
  EXPECT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.triangles.size(), 6u);  // 2x1 grid (4) + quad (2)
  EXPECT_EQ(s.num_textures, 1);
  EXPECT_EQ(s.background_rgb[2], 30);
  EXPECT_NEAR(s.direction_to_light.norm(), 1.0, 1e-12);
  ASSERT_TRUE(s.materials[0].texture);
  EXPECT_EQ(s.materials[0].texture->width(), 64);
  EXPECT_EQ(s.materials[0].texture->levels(), 7);  // 64x32 .. 1x1
  EXPECT_FALSE(s.materials[1].texture);
  EXPECT_FLOAT_EQ(s.materials[1].color_rgb[1], 150.0f);
  // Floor normal is along the light: ambient + diffuse; the wall is lit edge-on.
  EXPECT_NEAR(s.triangles[0].shade, 1.0, 1e-6);
  EXPECT_NEAR(s.triangles[5].shade, 0.4, 1e-6);
  // T_world_mesh moved the wall by 5 m along y.
  double max_y = 0;
  for (const auto& t : s.triangles)
    if (t.material == 1)
      for (int k = 0; k < 3; ++k) max_y = std::max(max_y, s.vertices[t.v[k]].y());
  EXPECT_DOUBLE_EQ(max_y, 5.0);
}

TEST(Scene, ErrorsNameTheKeyPathOrFile) {
  struct Case {
    std::string from, to, expect;
    StatusCode code = StatusCode::kInvalidArgument;
  } cases[] = {
      {"version: 1\n", "version: 1\nbogus: 3\n", "scene.yaml: bogus: unknown key"},
      {"    obj: meshes/floor.obj\n", "    obj: meshes/floor.obj\n    textur: x.png\n",
       "meshes[0].textur: unknown key"},
      {"  ambient: 0.4", "  ambient: 2", "lighting.ambient: must be in [0, 1]"},
      {"  diffuse: 0.6", "  diffuse: 0.6\n  specular: 1", "lighting.specular: unknown key"},
      {"format: nerfvins-mesh-scene", "format: other", "format: must be 'nerfvins-mesh-scene'"},
      {"version: 1", "version: 2", "version: must be 1"},
      {"obj: meshes/wall.obj", "obj: meshes/nope.obj", "meshes[1].obj: file '"},
      {"texture: textures/floor.png", "texture: textures/missing.png", "meshes[0].texture: file '"},
      {"    color_rgb: [100, 150, 200]\n", "", "meshes[1]: needs 'texture'"},
      {"color_rgb: [100, 150, 200]", "color_rgb: [100, 150, 300]", "meshes[1].color_rgb[2]"},
      {"background_rgb: [10, 20, 30]", "background_rgb: [10, 20]",
       "background_rgb: must be a list of 3"},
      {"q_xyzw: [0, 0, 0, 1]", "q_xyzw: [0, 0, 0, 2]",
       "meshes[1].T_world_mesh.q_xyzw: must be a unit"},
      {"meshes:\n", "meshes: []\nx:\n", "scene.yaml: x: unknown key"},
      {"name: test_scene", "name: [unclosed", "invalid YAML"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string dir = WriteEdited("case" + std::to_string(i++), c.from, c.to);
    Result<std::shared_ptr<const Scene>> r = LoadScene(dir);
    ASSERT_FALSE(r.ok()) << "accepted: " << c.to;
    EXPECT_EQ(r.status().code(), c.code) << r.status().ToString();
    EXPECT_NE(r.status().message().find(c.expect), std::string::npos)
        << "got: " << r.status().message() << "\nexpected: " << c.expect;
    EXPECT_NE(r.status().message().find("scene.yaml"), std::string::npos) << r.status().message();
  }
}

TEST(Scene, ObjErrorsCarryTheMeshKeyAndObjLine) {
  const std::string dir = WriteEdited("objerr", "", "");
  std::ofstream(dir + "/meshes/wall.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 9\n";
  Result<std::shared_ptr<const Scene>> r = LoadScene(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("meshes[1].obj"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("wall.obj:3: vertex index 9"), std::string::npos)
      << r.status().message();
}

TEST(Scene, TexturedMeshWithoutTexcoordsIsAnError) {
  const std::string dir = WriteEdited("nouv", "", "");
  std::ofstream(dir + "/meshes/floor.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  Result<std::shared_ptr<const Scene>> r = LoadScene(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("no texture coordinates"), std::string::npos)
      << r.status().message();
}

TEST(Scene, BadTextureFileIsDataLoss) {
  const std::string dir = WriteEdited("badpng", "", "");
  std::ofstream(dir + "/textures/floor.png") << "this is not a png";
  Result<std::shared_ptr<const Scene>> r = LoadScene(dir);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("floor.png"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("meshes[0].texture"), std::string::npos);
}

TEST(Scene, MissingSceneYamlIsNotFound) {
  Result<std::shared_ptr<const Scene>> r = LoadScene("/nonexistent/scene");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find("/nonexistent/scene/scene.yaml"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::mesh
