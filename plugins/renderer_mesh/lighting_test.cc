// Unit tests of the lights shading model (lighting.h): sRGB transfer, the
// scene keys, per-pixel irradiance against the closed form, and shadows where
// the geometry puts them.
#include "plugins/renderer_mesh/lighting.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <string>

#include "plugins/renderer_mesh/rasterizer.h"
#include "plugins/renderer_mesh/scene.h"
#include "plugins/renderer_mesh/test_scene.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::mesh {
namespace {

namespace ts = test_scene;

/// Writes `spec`, replaces its `lighting:` block by `lighting_yaml` and
/// appends `extra_mesh_keys[name]` lines under the mesh `name`.
std::string WriteLitScene(const std::string& tag, const ts::Spec& spec,
                          const std::string& lighting_yaml,
                          const std::vector<std::pair<std::string, std::string>>& mesh_keys = {}) {
  const std::string dir = testkit::MakeTempDir(tag);
  EXPECT_TRUE(ts::WriteScene(dir, spec).ok());
  std::ifstream in(dir + "/scene.yaml");
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t a = s.find("lighting:\n");
  const size_t b = s.find("meshes:\n");
  EXPECT_NE(a, std::string::npos);
  s = s.substr(0, a) + lighting_yaml + s.substr(b);
  for (const auto& [name, key] : mesh_keys) {
    const std::string tagline = "  - name: " + name + "\n";
    const size_t p = s.find(tagline);
    EXPECT_NE(p, std::string::npos) << name;
    s.insert(p + tagline.size(), "    " + key + "\n");
  }
  std::ofstream(dir + "/scene.yaml", std::ios::trunc) << s;
  return dir;
}

Camera Pinhole(int w, int h, double f) {
  return *Camera::Create(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0, DistortionModel::kNone,
                         Vec4::Zero());
}

/// A camera at (x0, 0, h) looking straight down (OpenCV axes: x = world x,
/// y = world -y, z = world -z).
SE3d LookingDown(double h, double x0 = 0.0) {
  Mat3 R;
  R.col(0) = Vec3(1, 0, 0);
  R.col(1) = Vec3(0, -1, 0);
  R.col(2) = Vec3(0, 0, -1);
  return SE3d(R, Vec3(x0, 0, h));
}

/// The floor point pixel (u, v) sees from LookingDown(h, x0) (floor z = 0).
Vec3 FloorPoint(const Camera& cam, double h, double u, double v, double x0 = 0.0) {
  const double x = (u - cam.cx()) / cam.fx(), y = (v - cam.cy()) / cam.fy();
  return Vec3(x0 + x * h, -y * h, 0.0);
}

/// A white 4 x 4 m floor (flat colour), centred on the origin.
ts::Spec WhiteFloor() {
  ts::Spec spec;
  ts::Mesh floor = ts::Quad("floor", Vec3(-2, -2, 0), Vec3(4, 0, 0), Vec3(0, 4, 0), 4, 4);
  floor.color_rgb = {255, 255, 255};
  spec.meshes.push_back(floor);
  return spec;
}

Result<RenderBuffers> RenderScene(const std::string& dir, const SE3d& T_world_cam,
                                  const Camera& cam) {
  NV_ASSIGN_OR_RETURN(std::shared_ptr<const Scene> scene, LoadScene(dir));
  ThreadPool pool(2);
  Rasterizer r;
  RenderBuffers out;
  NV_RETURN_IF_ERROR(r.Render(*scene, T_world_cam, cam, RenderSettings(), pool, &out));
  return out;
}

int Px(const RenderBuffers& b, int u, int v, int c) {
  return b.rgb[3 * (static_cast<size_t>(v) * b.width + u) + c];
}

TEST(Srgb, TransferFunctionAndTables) {
  EXPECT_NEAR(SrgbToLinear(0.5), 0.21404, 1e-5);
  EXPECT_NEAR(LinearToSrgb(0.21404), 0.5, 1e-5);
  EXPECT_DOUBLE_EQ(SrgbToLinear(0.0), 0.0);
  EXPECT_DOUBLE_EQ(LinearToSrgb(1.0), 1.0);
  for (double e = 0.0; e <= 1.0; e += 0.01) EXPECT_NEAR(LinearToSrgb(SrgbToLinear(e)), e, 1e-9);
  const SrgbTables& t = GetSrgbTables();
  for (int level = 0; level <= 255; ++level)
    EXPECT_EQ(t.Encode(t.Decode(static_cast<float>(level))), level) << level;
  EXPECT_EQ(t.Encode(2.0f), 255);
  EXPECT_EQ(t.Encode(-1.0f), 0);
}

TEST(LightsModel, ParsesLightsAndNamesBadKeys) {
  const std::string lights =
      "lighting:\n  model: lights\n  ambient_rgb: [0.1, 0.1, 0.1]\n  lights:\n"
      "    - type: directional\n      direction_to_light: [0, 0, 2]\n"
      "      color_rgb: [1, 0.9, 0.8]\n      shadow_map_size: 256\n"
      "    - type: point\n      position: [0, 0, 2]\n      color_rgb: [4, 4, 4]\n"
      "      shadows: false\n";
  {
    auto s = LoadScene(
        WriteLitScene("lights_ok", WhiteFloor(), lights, {{"floor", "casts_shadows: false"}}));
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const Scene& scene = **s;
    EXPECT_EQ(scene.shading, ShadingModel::kLights);
    ASSERT_EQ(scene.lights.size(), 2u);
    EXPECT_NEAR(scene.lights[0].direction_to_light.z(), 1.0, 1e-12);
    EXPECT_FLOAT_EQ(scene.lights[0].color_rgb[2], 0.8f);
    EXPECT_EQ(scene.lights[1].type, Light::Type::kPoint);
    ASSERT_EQ(scene.shadow_maps.size(), 2u);
    ASSERT_NE(scene.shadow_maps[0], nullptr);
    EXPECT_EQ(scene.shadow_maps[0]->size(), 256);
    EXPECT_EQ(scene.shadow_maps[0]->covered_texels(), 0);  // the floor casts no shadows
    EXPECT_EQ(scene.shadow_maps[1], nullptr);
    EXPECT_FALSE(scene.materials[0].casts_shadows);
  }
  struct Case {
    std::string lighting, expect;
  };
  const Case cases[] = {
      {"lighting:\n  model: lights\n  diffuse: 0.5\n", "lighting.diffuse: unknown key"},
      {"lighting:\n  model: lit\n", "lighting.model: must be 'flat' or 'lights'"},
      {"lighting:\n  model: lights\n  lights:\n    - type: point\n      position: [0, 0, 1]\n"
       "      colour: [1, 1, 1]\n",
       "lighting.lights[0].colour: unknown key"},
      {"lighting:\n  model: lights\n  lights:\n    - type: spot\n",
       "lighting.lights[0].type: must be 'directional' or 'point'"},
      {"lighting:\n  model: lights\n  lights:\n    - type: point\n",
       "lighting.lights[0].position: missing"},
      {"lighting:\n  model: lights\n  lights:\n    - type: directional\n"
       "      direction_to_light: [0, 0, 1]\n      shadow_map_size: 10\n",
       "lighting.lights[0].shadow_map_size: must be an integer in [64, 8192]"},
      {"lighting:\n  model: lights\n  ambient_rgb: [0.1, -1, 0]\n",
       "lighting.ambient_rgb[1]: must be in [0, 1000]"},
  };
  for (const Case& c : cases) {
    auto s = LoadScene(WriteLitScene("lights_bad", WhiteFloor(), c.lighting));
    ASSERT_FALSE(s.ok()) << c.lighting;
    EXPECT_NE(s.status().message().find(c.expect), std::string::npos) << s.status().ToString();
  }
  // casts_shadows only means something with lights.
  auto s = LoadScene(WriteLitScene("flat_casts", WhiteFloor(), "lighting:\n  ambient: 1\n",
                                   {{"floor", "casts_shadows: false"}}));
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("meshes[0].casts_shadows: only applies"), std::string::npos)
      << s.status().ToString();
}

TEST(LightsModel, PointLightIrradianceMatchesTheClosedForm) {
  // Point light 2 m above the origin, irradiance 3 at 1 m; ambient 0.05.
  const std::string dir = WriteLitScene("point_irradiance", WhiteFloor(),
                                        "lighting:\n  model: lights\n  ambient_rgb: [0.05, 0.05, "
                                        "0.05]\n  lights:\n    - type: point\n      position: [0, "
                                        "0, 2]\n      color_rgb: [3, 3, 3]\n      shadows: true\n");
  const Camera cam = Pinhole(200, 160, 160.0);  // sees x in +-1.56 m, inside the floor
  const double H = 2.5;
  auto img = RenderScene(dir, LookingDown(H), cam);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  const Vec3 light(0, 0, 2);
  double max_err = 0.0;
  for (int v = 5; v < cam.height(); v += 15) {
    for (int u = 5; u < cam.width(); u += 15) {
      const Vec3 p = FloorPoint(cam, H, u, v);
      const Vec3 d = light - p;
      const double E = 0.05 + 3.0 * (d.z() / d.norm()) / d.squaredNorm();
      const double expected = 255.0 * LinearToSrgb(std::min(1.0, E));
      for (int c = 0; c < 3; ++c) {
        const double err = std::abs(Px(*img, u, v, c) - expected);
        if (err > 1.0 && max_err <= 1.0)
          ADD_FAILURE() << "pixel (" << u << ", " << v << ") floor " << p.transpose() << ": "
                        << Px(*img, u, v, c) << " vs " << expected;
        max_err = std::max(max_err, err);
      }
    }
  }
  EXPECT_LE(max_err, 1.0);  // 8-bit rounding + the encode table
}

TEST(LightsModel, ShadowsFallWhereTheOccluderBlocksTheLight) {
  // A 0.4 m cube floating at z in [1, 1.4], centred over (0.5, 0). A point
  // light directly above at (0.5, 0, 3) shadows the floor square
  // max(|x - 0.5|, |y|) < 0.2 * 3 / 1.6 (the top face, 1.6 m below the light,
  // projects widest); light from straight above shadows max(..) < 0.2.
  ts::Spec spec = WhiteFloor();
  ts::Mesh box = ts::Box("box", Vec3(0.5, 0.0, 1.2), Vec3(0.4, 0.4, 0.4));
  box.color_rgb = {255, 255, 255};
  spec.meshes.push_back(box);
  for (const std::string type : {"point", "directional"}) {
    const std::string light =
        type == "point"
            ? "    - type: point\n      position: [0.5, 0, 3]\n      color_rgb: [9, 9, 9]\n"
              "      shadow_map_size: 1024\n      shadow_softness_texels: 0\n"
            : "    - type: directional\n      direction_to_light: [0, 0, 1]\n"
              "      color_rgb: [1, 1, 1]\n      shadow_map_size: 2048\n"
              "      shadow_softness_texels: 0\n";
    const std::string dir = WriteLitScene(
        "shadow_" + type, spec,
        "lighting:\n  model: lights\n  ambient_rgb: [0.1, 0.1, 0.1]\n  lights:\n" + light,
        {{"floor", "casts_shadows: true"}});
    // Camera under the box, looking down at the floor.
    const Camera cam = Pinhole(320, 240, 200.0);
    const double H = 0.9;
    auto img = RenderScene(dir, LookingDown(H, 0.5), cam);
    ASSERT_TRUE(img.ok()) << img.status().ToString();
    const double half = type == "point" ? 0.2 * 3.0 / 1.6 : 0.2;  // half side of the shadow
    int checked_in = 0, checked_out = 0, wrong = 0;
    const int ambient_level = static_cast<int>(std::lround(255.0 * LinearToSrgb(0.1)));
    for (int v = 0; v < cam.height(); v += 3) {
      for (int u = 0; u < cam.width(); u += 3) {
        const Vec3 p = FloorPoint(cam, H, u, v, 0.5);
        const double dx = std::abs(p.x() - 0.5), dy = std::abs(p.y());
        const double edge = std::max(dx, dy) - half;
        if (std::abs(edge) < 0.02) continue;  // within 2 cm of the shadow edge
        const int level = Px(*img, u, v, 1);
        if (edge < 0) {
          ++checked_in;
          wrong += std::abs(level - ambient_level) > 1;
        } else {
          ++checked_out;
          wrong += level < ambient_level + 40;
        }
      }
    }
    EXPECT_GT(checked_in, 200) << type;
    EXPECT_GT(checked_out, 200) << type;
    EXPECT_EQ(wrong, 0) << type;
  }
}

TEST(LightsModel, UnlitFacesAndAmbientOnly) {
  // A directional light from below the floor lights nothing the camera sees
  // (the floor's normal faces the camera); ambient (1, 1, 1) reproduces the
  // encoded colour.
  ts::Spec spec = WhiteFloor();
  spec.meshes[0].color_rgb = {200, 120, 40};
  const std::string dir = WriteLitScene("unlit", spec,
                                        "lighting:\n  model: lights\n  ambient_rgb: [1, 1, 1]\n"
                                        "  lights:\n    - type: directional\n"
                                        "      direction_to_light: [0, 0, -1]\n"
                                        "      color_rgb: [5, 5, 5]\n");
  const Camera cam = Pinhole(64, 48, 40.0);
  auto img = RenderScene(dir, LookingDown(2.0), cam);
  ASSERT_TRUE(img.ok()) << img.status().ToString();
  for (int v = 0; v < cam.height(); ++v) {
    for (int u = 0; u < cam.width(); ++u) {
      EXPECT_EQ(Px(*img, u, v, 0), 200);
      EXPECT_EQ(Px(*img, u, v, 1), 120);
      EXPECT_EQ(Px(*img, u, v, 2), 40);
    }
  }
}

}  // namespace
}  // namespace nerfvins::mesh
