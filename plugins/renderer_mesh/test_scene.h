// Writes mesh scene folders (SCENE_FORMAT.md) for the renderer_mesh tests and
// benchmark: OBJ files, PNG textures and scene.yaml. Deterministic (seeded).
#pragma once

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::mesh::test_scene {

struct Mesh {
  std::string name;
  std::vector<Vec3> positions;                ///< mesh frame
  std::vector<Vec2> uvs;                      ///< one per position (OBJ convention, v up)
  std::vector<std::array<int, 3>> triangles;  ///< 0-based indices
  cv::Mat texture;                            ///< CV_8UC3 R,G,B; empty = flat colour
  std::array<int, 3> color_rgb{200, 200, 200};
  std::string wrap;       ///< "" (default), "repeat" or "clamp"
  bool has_pose = false;  ///< write T_world_mesh
  SE3d T_world_mesh;
};

struct Spec {
  std::string name = "test_scene";
  std::array<int, 3> background_rgb{0, 0, 0};
  double ambient = 1.0;
  double diffuse = 0.0;
  Vec3 direction_to_light = Vec3(0, 0, 1);
  std::vector<Mesh> meshes;
};

/// Writes <dir>/scene.yaml, <dir>/meshes/<name>.obj, <dir>/textures/<name>.png.
Status WriteScene(const std::string& dir, const Spec& spec);

/// A planar grid: corner `origin`, edges `edge_u` and `edge_v` (metres),
/// (nu x nv) cells, two triangles each. Texture coordinates run from (0, 0)
/// at `origin` to (repeat_u, repeat_v) at origin + edge_u + edge_v; the
/// texture's top row is at origin + edge_v (OBJ: v up).
Mesh Quad(const std::string& name, const Vec3& origin, const Vec3& edge_u, const Vec3& edge_v,
          int nu = 1, int nv = 1, double repeat_u = 1.0, double repeat_v = 1.0);
/// An axis-aligned box (12 triangles, each face mapped to the whole texture).
Mesh Box(const std::string& name, const Vec3& center, const Vec3& size);
/// A closed cylinder along world z: `segments` around, `rings` along.
Mesh Cylinder(const std::string& name, const Vec3& base_center, double radius, double height,
              int segments, int rings);
/// A UV sphere.
Mesh Sphere(const std::string& name, const Vec3& center, double radius, int segments, int rings);

/// Random coloured blobs + fine noise, w x h RGB (seeded).
cv::Mat NoiseTexture(int w, int h, uint32_t seed);
/// Black/white checkerboard with `cell` px squares.
cv::Mat CheckerTexture(int w, int h, int cell);

/// A room (floor, 4 walls, ceiling, posters), a table (top + 4 legs) and
/// objects (boxes, cylinders, spheres) around the origin; z up, table top at
/// z = 0.75 m. 9540 textured triangles, 32 meshes.
Spec ArTableLikeScene();

}  // namespace nerfvins::mesh::test_scene
