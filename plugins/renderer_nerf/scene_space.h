// The map of the field's model space, the unit cube [0,1]^3, into the map.
//
// aabb: an axis-aligned box of the map, scaled isotropically (one scale for
//   all axes, so distances and densities stay isotropic) and centred:
//       p_model = (p_map - origin) * scale,   scale = 1 / (largest box side).
//   A ray keeps its unit direction; t_model = t_map * scale.
//
// ndc: normalized device coordinates of a reference camera `ref` (OpenCV
//   axes, z forward; Mildenhall et al. 2020, appendix C, in our axes):
//       (X, Y, Z) = T_ref_map p_map,   ndc = (a_x X / Z, a_y Y / Z, 1 - 2 n / Z)
//       p_model = (ndc + 1) / 2
//   with n the near plane and a_x = f_x / (W / 2) / fov_scale. The reference
//   frustum from Z = n to Z = infinity fills the cube; model z is linear in
//   disparity 1/Z, so uniform steps in the cube sample near depths densely.
//   The projective map keeps rays straight: a map ray from o along d becomes a
//   model segment from m(o') (o' = o moved forward onto Z = n if it starts in
//   front of it) towards m(infinity) = ((a_x d_x / d_z + 1) / 2, (a_y d_y / d_z + 1) / 2, 1).
//   Rays with d_z <= 0 in the reference frame never reach the field.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::nerf {

/// A ray in model space: p(t) = o + t d, |d| = 1, inside the cube for t in [t_near, t_far].
struct ModelRay {
  Eigen::Vector3f o = Eigen::Vector3f::Zero();
  Eigen::Vector3f d = Eigen::Vector3f::UnitZ();
  float t_near = 0;
  float t_far = 0;
  /// aabb: z-depth (map metres along the render camera's z axis) = depth_per_t * t.
  /// ndc: depth is non-linear in t; use SceneSpace::SampleDepth.
  float depth_per_t = 0;
};

class SceneSpace {
 public:
  enum class Kind { kAabb = 0, kNdc = 1 };

  SceneSpace() = default;
  static Result<SceneSpace> Aabb(const Vec3& bounds_min, const Vec3& bounds_max);
  /// T_map_ref: pose of the reference camera (OpenCV axes); near > 0;
  /// ax, ay: the NDC scale factors a_x, a_y above.
  static Result<SceneSpace> Ndc(const SE3d& T_map_ref, double near, double ax, double ay);

  Kind kind() const { return kind_; }
  bool is_ndc() const { return kind_ == Kind::kNdc; }
  /// aabb: the box as given.
  const Vec3& bounds_min() const { return bounds_min_; }
  const Vec3& bounds_max() const { return bounds_max_; }
  /// aabb: model units per map metre.
  double scale() const { return scale_; }
  /// ndc: pose of the reference camera.
  const SE3d& T_map_ref() const { return T_map_ref_; }

  /// The model ray of a map ray (origin o, unit direction d) clipped to the
  /// cube. `forward` is the render camera's z axis in the map (for depth).
  /// Returns false if the ray misses the field.
  bool ToModelRay(const Vec3& o, const Vec3& d, const Vec3& forward, ModelRay* ray) const;

  Vec3 ModelToMap(const Vec3& p_model) const;
  /// False where the point has no model coordinates (ndc: behind the reference
  /// camera, Z <= 0; points before the near plane get model z < 0).
  bool MapToModel(const Vec3& p_map, Vec3* p_model) const;

  /// z-depth of the model point p_model for a camera at `origin` looking along `forward`.
  float SampleDepth(const Eigen::Vector3f& p_model, const Vec3& origin, const Vec3& forward) const;

  /// Serialized parameters (kind + 16 numbers), for the model file.
  std::array<double, 17> Serialize() const;
  static Result<SceneSpace> Deserialize(const std::array<double, 17>& v);

  std::string ToString() const;

 private:
  Kind kind_ = Kind::kAabb;
  Vec3 bounds_min_ = Vec3::Zero();
  Vec3 bounds_max_ = Vec3::Ones();
  Vec3 origin_ = Vec3::Zero();  // aabb: map point of model (0,0,0)
  double scale_ = 1.0;
  SE3d T_map_ref_;
  double near_ = 1.0, ax_ = 1.0, ay_ = 1.0;
};

/// Intersects p(t) = o + t d with the unit cube; false if it misses or the
/// intersection lies behind t_min.
bool IntersectUnitCube(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float t_min, float* t0,
                       float* t1);

}  // namespace nerfvins::nerf
