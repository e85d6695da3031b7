// A textured triangle scene loaded from a scene folder (SCENE_FORMAT.md).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "plugins/renderer_mesh/lighting.h"
#include "plugins/renderer_mesh/texture.h"

namespace nerfvins::mesh {

/// The surface of one mesh entry: a texture (or a flat colour) + wrap mode.
struct Material {
  std::string mesh_name;
  std::shared_ptr<const Texture> texture;  ///< NULL: flat `color_rgb`
  TextureWrap wrap = TextureWrap::kRepeat;
  std::array<float, 3> color_rgb{255.0f, 255.0f, 255.0f};
  /// Lights model: the mesh's triangles occlude lights in the shadow maps.
  bool casts_shadows = true;
};

/// How the renderer shades (SCENE_FORMAT.md, `lighting.model`).
enum class ShadingModel {
  /// Per-triangle, view-independent Lambert factor on the encoded texel:
  /// colour = texel * (ambient + diffuse |n . l|) (Triangle::shade).
  kFlat = 0,
  /// Per-pixel shading in linear light from `lights` with shadow maps, plus
  /// `ambient_rgb` (lighting.h).
  kLights = 1,
};

struct Scene {
  struct Triangle {
    std::array<int, 3> v;     ///< indices into `vertices`
    std::array<float, 6> uv;  ///< (u, v) of the three corners (OBJ convention)
    int material = 0;         ///< index into `materials`
    float shade = 1.0f;       ///< flat model: ambient + diffuse |n . l|, view-independent
    std::array<float, 3> normal{0.0f, 0.0f, 1.0f};  ///< unit world normal (winding order)
  };

  std::string dir;   ///< the scene folder (absolute)
  std::string name;  ///< informational
  std::array<uint8_t, 3> background_rgb{0, 0, 0};
  double ambient = 1.0;
  double diffuse = 0.0;
  Vec3 direction_to_light = Vec3(0.0, 0.0, 1.0);  ///< world frame, unit length

  ShadingModel shading = ShadingModel::kFlat;
  /// Lights model: linear irradiance that reaches every surface (sky, bounce light).
  std::array<float, 3> ambient_rgb{0.0f, 0.0f, 0.0f};
  std::vector<Light> lights;
  /// One per light (null where the light casts no shadows), built on load.
  std::vector<std::shared_ptr<const ShadowMap>> shadow_maps;

  std::vector<Vec3> vertices;  ///< world frame, metres (T_world_mesh applied)
  std::vector<Triangle> triangles;
  std::vector<Material> materials;
  int num_textures = 0;            ///< distinct texture files
  int num_degenerate_skipped = 0;  ///< zero-area triangles dropped on load
};

/// Loads <scene_dir>/scene.yaml and everything it references. Errors name
/// the file and the key path (e.g. "scene.yaml: meshes[2].texture: ...").
Result<std::shared_ptr<const Scene>> LoadScene(const std::string& scene_dir);

}  // namespace nerfvins::mesh
