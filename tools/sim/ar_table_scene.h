// The simulator's world: a textured "AR table" room, written as a mesh scene
// folder (plugins/renderer_mesh/SCENE_FORMAT.md) that renderer_mesh loads.
//
// World frame: the frame of the AR-table trajectories (z up, metres). The
// room is the box [-3.5, 3.5] x [-3.5, 3.5] x [0, 3] (floor at z = 0); the
// trajectories span x in [-1.7, 2.2], y in [-2.2, 1.7], z in [1.09, 1.69],
// so every camera stays >= 1.3 m from the walls and >= 1.3 m below the ceiling.
//
// Contents (all fixed in world coordinates, identical for every trajectory):
//   * floor, ceiling and four walls with procedural textures (multi-scale
//     value noise, shapes, text, small checker patches, gradients);
//   * posters on every wall (distinct images);
//   * a table (0.8 x 1.6 m top at z = 0.75 m) at the orbit centre with boxes,
//     cans, books, a pyramid and a tray on it;
//   * X-corner markers (2 x 2 black/white checkers, see ArTableMarkers()) on
//     the floor, the table and the walls, whose saddle points are known world
//     points for projection tests.
// Variants model environment change after mapping:
//   * kWhiteboard: adds a 1.5 x 1.0 m whiteboard with drawings on the -x wall
//     (centre y = -1.5, z = 1.0), in view in 13-38 % of the frames;
//   * kTableMoved: the table and everything on it shifted by
//     kTableMovedShift (0.98 m).
//
// Everything is generated from fixed seeds; the same variant always produces
// byte-identical files.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::sim {

enum class SceneVariant { kDefault = 0, kWhiteboard = 1, kTableMoved = 2 };

/// "default" | "whiteboard" | "table_moved".
const char* SceneVariantName(SceneVariant variant);
Result<SceneVariant> ParseSceneVariant(const std::string& name);

/// How the scene is lit (the renderer's shading, SCENE_FORMAT.md):
///   * kFlat: the per-triangle Lambert factor (ambient 0.5 + diffuse 0.5
///     |n . l|), no shadows: the clean simulator's world, unchanged;
///   * kDay: per-pixel shading ("lights" model): daylight through the windows
///     (a directional sun from (0.45, -0.55, 0.70), soft shadows) and a cool
///     sky ambient; the mapping run's lighting;
///   * kEvening: dimmer (about 1/4 of day on the floor) and warmer, a low sun
///     from the other side (-0.75, 0.45, 0.35) with a warm dim ambient;
///   * kLamp: one warm point light 1.5 m above the table at (0.55, -0.65,
///     2.25), hard shadows, almost no ambient.
/// The room's shell, the posters and the markers cast no shadows (a closed box
/// would otherwise block the sun); the table and everything on it do.
enum class SceneLighting { kFlat = 0, kDay = 1, kEvening = 2, kLamp = 3 };

/// "flat" | "day" | "evening" | "lamp".
const char* SceneLightingName(SceneLighting lighting);
Result<SceneLighting> ParseSceneLighting(const std::string& name);

/// Centre (x, y) of the orbit that the four AR-table trajectories share, in
/// world metres. Derived once by OrbitCentreFromTrajectories() over all poses
/// of /work/shared/data/trajectories/ar_table_0{1..4}.txt with the D455
/// T_imu_cam: the least-squares point closest to all camera optical axes is
/// (0.0476, -0.2944, 0.528); its height lies below the table top because the
/// cameras also look at the floor around the table. The table is centred on
/// (x, y). scene_test.cc recomputes it (must agree within 10 cm).
inline constexpr double kOrbitCentreX = 0.048;
inline constexpr double kOrbitCentreY = -0.294;

/// Height of the table top surface above the floor, metres.
inline constexpr double kTableTopZ = 0.75;

/// Shift of the table group in the kTableMoved variant, world metres. Chosen
/// among ~1 m shifts in 16 directions to keep the largest clearance between
/// the cameras of the four trajectories and the objects on the table (0.255 m
/// to the nearest object's bounding box, checked by scene_test.cc).
inline const Vec3 kTableMovedShift = Vec3(-0.9, -0.4, 0.0);

/// Axis-aligned box.
struct Aabb {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
  bool Contains(const Vec3& p, double margin = 0.0) const {
    return (p.array() >= min.array() + margin).all() && (p.array() <= max.array() - margin).all();
  }
  /// Euclidean distance from p to the box (0 inside).
  double Distance(const Vec3& p) const {
    return (min - p).cwiseMax(p - max).cwiseMax(Vec3::Zero()).norm();
  }
};

/// The inside of the room (floor to ceiling, wall to wall).
Aabb ArTableRoom();

/// A known world point: the saddle point of a 2 x 2 black/white checker
/// (an "X-corner") printed on a planar surface with outward normal `normal`.
struct SceneMarker {
  std::string name;
  Vec3 p_world = Vec3::Zero();
  Vec3 normal_world = Vec3::UnitZ();
  double size_m = 0.0;  ///< side of the 2 x 2 checker
};

/// Markers of a variant (the table markers move with the table).
std::vector<SceneMarker> ArTableMarkers(SceneVariant variant);

/// One textured triangle mesh (world coordinates once placed by T_world_mesh).
struct SceneMesh {
  std::string name;
  std::vector<Vec3> vertices;             ///< mesh frame, metres
  std::vector<Vec2> uvs;                  ///< OBJ convention: (0,0) bottom-left, v up
  std::vector<std::array<int, 3>> faces;  ///< 0-based indices, shared by vertices and uvs
  cv::Mat texture_bgr;                    ///< CV_8UC3 (BGR, as cv::imwrite expects)
  SE3d T_world_mesh;                      ///< placement
  bool placed = false;                    ///< write T_world_mesh to scene.yaml
  bool casts_shadows = true;              ///< lights model: occludes the lights
  /// World-frame bounding box of the placed vertices.
  Aabb WorldBounds() const;
};

/// A light of the "lights" shading model (plugins/renderer_mesh/lighting.h).
struct SceneLight {
  bool directional = true;
  Vec3 direction_to_light = Vec3::UnitZ();            ///< directional, world
  Vec3 position = Vec3::Zero();                       ///< point, world metres
  std::array<double, 3> color_rgb = {1.0, 1.0, 1.0};  ///< linear irradiance (point: at 1 m)
  int shadow_map_size = 2048;
  double shadow_softness_texels = 1.0;
};

struct Scene {
  std::string name;
  std::vector<SceneMesh> meshes;
  double ambient = 0.5;
  double diffuse = 0.5;
  Vec3 direction_to_light = Vec3(0.5, -0.6, 0.8);
  std::array<int, 3> background_rgb = {0, 0, 0};
  /// kFlat writes ambient / diffuse / direction_to_light (model flat); the
  /// others write `ambient_rgb` and `lights` (model lights).
  SceneLighting lighting = SceneLighting::kFlat;
  std::array<double, 3> ambient_rgb = {0.0, 0.0, 0.0};
  std::vector<SceneLight> lights;
};

/// Builds the AR-table world in memory (deterministic), lit flat.
Scene BuildArTableScene(SceneVariant variant);

/// Sets scene->lighting and the lights of a preset (see SceneLighting).
void ApplySceneLighting(SceneLighting lighting, Scene* scene);

/// Writes a scene folder: dir/scene.yaml, dir/meshes/<name>.obj,
/// dir/textures/<name>.png. Creates dir; overwrites existing files.
Status WriteScene(const Scene& scene, const std::string& dir);

/// BuildArTableScene + ApplySceneLighting + WriteScene.
Status WriteArTableScene(const std::string& dir, SceneVariant variant,
                         SceneLighting lighting = SceneLighting::kFlat);

/// The least-squares point closest to the optical axes of all cameras
/// T_world_cam = T_world_imu(i) * T_imu_cam over every pose of every
/// trajectory:  x = (sum_i P_i)^-1 sum_i P_i c_i,  P_i = I - d_i d_i^T,
/// with c_i the camera centre and d_i its optical axis in the world.
Result<Vec3> OrbitCentreFromTrajectories(const std::vector<std::vector<StampedPose>>& trajectories,
                                         const SE3d& T_imu_cam);

}  // namespace nerfvins::sim
