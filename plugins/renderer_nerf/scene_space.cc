#include "plugins/renderer_nerf/scene_space.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace nerfvins::nerf {

bool IntersectUnitCube(const Eigen::Vector3f& o, const Eigen::Vector3f& d, float t_min, float* t0,
                       float* t1) {
  float lo = t_min, hi = std::numeric_limits<float>::max();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12f) {
      if (o[a] < 0.0f || o[a] > 1.0f) return false;
      continue;
    }
    const float inv = 1.0f / d[a];
    float ta = (0.0f - o[a]) * inv, tb = (1.0f - o[a]) * inv;
    if (ta > tb) std::swap(ta, tb);
    lo = std::max(lo, ta);
    hi = std::min(hi, tb);
  }
  if (!(hi > lo)) return false;
  *t0 = lo;
  *t1 = hi;
  return true;
}

Result<SceneSpace> SceneSpace::Aabb(const Vec3& bmin, const Vec3& bmax) {
  if (!bmin.allFinite() || !bmax.allFinite() || !((bmax - bmin).minCoeff() > 0.0))
    return InvalidArgumentError(
        "scene bounds must be finite with max > min on every axis, got min (" +
        std::to_string(bmin.x()) + ", " + std::to_string(bmin.y()) + ", " +
        std::to_string(bmin.z()) + ") max (" + std::to_string(bmax.x()) + ", " +
        std::to_string(bmax.y()) + ", " + std::to_string(bmax.z()) + ")");
  SceneSpace s;
  s.kind_ = Kind::kAabb;
  s.bounds_min_ = bmin;
  s.bounds_max_ = bmax;
  const double side = (bmax - bmin).maxCoeff();
  s.scale_ = 1.0 / side;
  s.origin_ = 0.5 * (bmin + bmax) - Vec3::Constant(0.5 * side);
  return s;
}

Result<SceneSpace> SceneSpace::Ndc(const SE3d& T_map_ref, double near, double ax, double ay) {
  if (!(near > 0.0) || !(ax > 0.0) || !(ay > 0.0) || !std::isfinite(near) || !std::isfinite(ax) ||
      !std::isfinite(ay))
    return InvalidArgumentError("ndc space needs near > 0 and positive scales, got near " +
                                std::to_string(near) + ", a_x " + std::to_string(ax) + ", a_y " +
                                std::to_string(ay));
  SceneSpace s;
  s.kind_ = Kind::kNdc;
  s.T_map_ref_ = T_map_ref;
  s.near_ = near;
  s.ax_ = ax;
  s.ay_ = ay;
  return s;
}

bool SceneSpace::ToModelRay(const Vec3& o, const Vec3& d, const Vec3& forward,
                            ModelRay* ray) const {
  if (kind_ == Kind::kAabb) {
    ray->o = ((o - origin_) * scale_).cast<float>();
    ray->d = d.cast<float>();
    ray->depth_per_t = static_cast<float>(d.dot(forward) / scale_);
    return IntersectUnitCube(ray->o, ray->d, 0.0f, &ray->t_near, &ray->t_far);
  }
  const SE3d T_ref_map = T_map_ref_.inverse();
  Vec3 o_ref = T_ref_map * o;
  const Vec3 d_ref = T_ref_map.q() * d;
  if (d_ref.z() <= 1e-9) return false;
  if (o_ref.z() < near_) o_ref += ((near_ - o_ref.z()) / d_ref.z()) * d_ref;
  const Vec3 m0(0.5 * (ax_ * o_ref.x() / o_ref.z() + 1.0),
                0.5 * (ay_ * o_ref.y() / o_ref.z() + 1.0), 0.5 * (2.0 - 2.0 * near_ / o_ref.z()));
  const Vec3 m_inf(0.5 * (ax_ * d_ref.x() / d_ref.z() + 1.0),
                   0.5 * (ay_ * d_ref.y() / d_ref.z() + 1.0), 1.0);
  const Vec3 seg = m_inf - m0;
  const double len = seg.norm();
  if (!(len > 1e-12)) return false;
  ray->o = m0.cast<float>();
  ray->d = (seg / len).cast<float>();
  ray->depth_per_t = 0.0f;
  float t0, t1;
  if (!IntersectUnitCube(ray->o, ray->d, 0.0f, &t0, &t1)) return false;
  ray->t_near = t0;
  // Stop a little before model z = 1 (infinite depth).
  ray->t_far = std::min(t1, static_cast<float>(len * (1.0 - 1e-4)));
  return ray->t_far > ray->t_near;
}

Vec3 SceneSpace::ModelToMap(const Vec3& p) const {
  if (kind_ == Kind::kAabb) return origin_ + p / scale_;
  const double z_ndc = std::min(2.0 * p.z() - 1.0, 1.0 - 1e-7);
  const double Z = 2.0 * near_ / (1.0 - z_ndc);
  const Vec3 p_ref((2.0 * p.x() - 1.0) * Z / ax_, (2.0 * p.y() - 1.0) * Z / ay_, Z);
  return T_map_ref_ * p_ref;
}

bool SceneSpace::MapToModel(const Vec3& p_map, Vec3* p) const {
  if (kind_ == Kind::kAabb) {
    *p = (p_map - origin_) * scale_;
    return true;
  }
  const Vec3 q = T_map_ref_.inverse() * p_map;
  if (q.z() <= 1e-12) return false;  // behind the reference camera (in front of near: model z < 0)
  *p = Vec3(0.5 * (ax_ * q.x() / q.z() + 1.0), 0.5 * (ay_ * q.y() / q.z() + 1.0),
            1.0 - near_ / q.z());
  return true;
}

float SceneSpace::SampleDepth(const Eigen::Vector3f& p_model, const Vec3& origin,
                              const Vec3& forward) const {
  return static_cast<float>((ModelToMap(p_model.cast<double>()) - origin).dot(forward));
}

std::array<double, 17> SceneSpace::Serialize() const {
  std::array<double, 17> v{};
  v[0] = static_cast<double>(kind_);
  if (kind_ == Kind::kAabb) {
    for (int i = 0; i < 3; ++i) {
      v[1 + i] = bounds_min_[i];
      v[4 + i] = bounds_max_[i];
    }
  } else {
    const Quat& q = T_map_ref_.q();
    v[1] = q.x();
    v[2] = q.y();
    v[3] = q.z();
    v[4] = q.w();
    for (int i = 0; i < 3; ++i) v[5 + i] = T_map_ref_.p()[i];
    v[8] = near_;
    v[9] = ax_;
    v[10] = ay_;
  }
  return v;
}

Result<SceneSpace> SceneSpace::Deserialize(const std::array<double, 17>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return DataLossError("scene space parameters are not finite");
  if (v[0] == 0.0) return Aabb(Vec3(v[1], v[2], v[3]), Vec3(v[4], v[5], v[6]));
  if (v[0] == 1.0) {
    const Quat q(v[4], v[1], v[2], v[3]);
    if (std::abs(q.norm() - 1.0) > 1e-6)
      return DataLossError("ndc reference rotation is not a unit quaternion");
    return Ndc(SE3d(q, Vec3(v[5], v[6], v[7])), v[8], v[9], v[10]);
  }
  return DataLossError("unknown scene space kind " + std::to_string(v[0]));
}

std::string SceneSpace::ToString() const {
  std::ostringstream s;
  s.precision(4);
  if (kind_ == Kind::kAabb) {
    s << "aabb min (" << bounds_min_.x() << ", " << bounds_min_.y() << ", " << bounds_min_.z()
      << ") max (" << bounds_max_.x() << ", " << bounds_max_.y() << ", " << bounds_max_.z()
      << ") m";
  } else {
    s << "ndc near " << near_ << " m, a = (" << ax_ << ", " << ay_ << ")";
  }
  return s.str();
}

}  // namespace nerfvins::nerf
