// SO(3), SE(3) and Sim(3) on Eigen: the one place the pose conventions live.
//
// Conventions (see docs/ARCHITECTURE.md, "Frames"):
//  * `T_a_b` is the pose of frame b in frame a; it maps b-coordinates to a:
//        p_a = T_a_b * p_b,      T_a_c = T_a_b * T_b_c.
//    `R_a_b` is its rotation, `p_a_b` the origin of b expressed in a.
//  * Quaternions are Eigen's Hamilton quaternions (w + xi + yj + zk), always
//    unit norm. On disk and on the wire they are spelled x, y, z, w.
//  * Exp/Log use the standard axis-angle parametrization: Exp(w) = rotation of
//    |w| about w/|w|. The SE(3) tangent is ordered [rho (translation); phi
//    (rotation)]:  Exp([rho; phi]) = (Exp(phi), J_l(phi) rho).
//  * Jr/Jl are the right and left Jacobians of SO(3):
//        Exp(phi + dphi) ~= Exp(phi) Exp(Jr(phi) dphi) ~= Exp(Jl(phi) dphi) Exp(phi).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace nerfvins {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat2 = Eigen::Matrix2d;
using Mat3 = Eigen::Matrix3d;
using Mat4 = Eigen::Matrix4d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Quat = Eigen::Quaterniond;

/// [v]_x such that Skew(a) * b = a.cross(b).
inline Mat3 Skew(const Vec3& v) {
  Mat3 S;
  S << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return S;
}

/// Inverse of Skew for a skew-symmetric matrix (uses the antisymmetric part).
inline Vec3 Vee(const Mat3& S) {
  return 0.5 * Vec3(S(2, 1) - S(1, 2), S(0, 2) - S(2, 0), S(1, 0) - S(0, 1));
}

/// Rotation matrix of the axis-angle vector phi (Rodrigues).
inline Mat3 ExpSO3(const Vec3& phi) {
  const double theta2 = phi.squaredNorm();
  const Mat3 K = Skew(phi);
  if (theta2 < 1e-16) return Mat3::Identity() + K + 0.5 * K * K;
  const double theta = std::sqrt(theta2);
  return Mat3::Identity() + (std::sin(theta) / theta) * K +
         ((1.0 - std::cos(theta)) / theta2) * K * K;
}

/// Unit quaternion of the axis-angle vector phi.
inline Quat ExpQuat(const Vec3& phi) {
  const double theta = phi.norm();
  if (theta < 1e-8) {
    Quat q(1.0, 0.5 * phi.x(), 0.5 * phi.y(), 0.5 * phi.z());
    return q.normalized();
  }
  const Vec3 axis = phi / theta;
  const double s = std::sin(0.5 * theta);
  return Quat(std::cos(0.5 * theta), s * axis.x(), s * axis.y(), s * axis.z());
}

/// Axis-angle vector of a unit quaternion, with |result| in [0, pi].
inline Vec3 LogQuat(const Quat& q_in) {
  Quat q = q_in.normalized();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // shortest path
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-10) return 2.0 * v / q.w();  // small angle: 2 v / w
  const double theta = 2.0 * std::atan2(s, q.w());
  return (theta / s) * v;
}

/// Axis-angle vector of a rotation matrix, with |result| in [0, pi].
inline Vec3 LogSO3(const Mat3& R) { return LogQuat(Quat(R)); }

/// Right Jacobian of SO(3): Exp(phi + d) ~= Exp(phi) Exp(Jr(phi) d).
inline Mat3 RightJacobianSO3(const Vec3& phi) {
  const double theta2 = phi.squaredNorm();
  const Mat3 K = Skew(phi);
  if (theta2 < 1e-12) return Mat3::Identity() - 0.5 * K + (1.0 / 6.0) * K * K;
  const double theta = std::sqrt(theta2);
  return Mat3::Identity() - ((1.0 - std::cos(theta)) / theta2) * K +
         ((theta - std::sin(theta)) / (theta2 * theta)) * K * K;
}

/// Left Jacobian of SO(3): Jl(phi) = Jr(-phi).
inline Mat3 LeftJacobianSO3(const Vec3& phi) { return RightJacobianSO3(-phi); }

/// Inverse of the right Jacobian of SO(3).
inline Mat3 RightJacobianInvSO3(const Vec3& phi) {
  const double theta2 = phi.squaredNorm();
  const Mat3 K = Skew(phi);
  if (theta2 < 1e-12) return Mat3::Identity() + 0.5 * K + (1.0 / 12.0) * K * K;
  const double theta = std::sqrt(theta2);
  const double coef = (1.0 / theta2) - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  return Mat3::Identity() + 0.5 * K + coef * K * K;
}

/// Rigid transform T_a_b = (R_a_b, p_a_b), stored as a unit quaternion + translation.
class SE3d {
 public:
  SE3d() : q_(Quat::Identity()), p_(Vec3::Zero()) {}
  SE3d(const Quat& q, const Vec3& p) : q_(q.normalized()), p_(p) {}
  SE3d(const Mat3& R, const Vec3& p) : q_(Quat(R).normalized()), p_(p) {}
  /// From a 4x4 homogeneous matrix (the rotation block is re-orthonormalized).
  explicit SE3d(const Mat4& T)
      : q_(Quat(Mat3(T.block<3, 3>(0, 0))).normalized()), p_(T.block<3, 1>(0, 3)) {}

  static SE3d Identity() { return SE3d(); }
  /// From a quaternion that is already unit norm (e.g. read back from a
  /// message or file that stored one): kept as is, without renormalizing, so
  /// a pose round-trips bit-exactly. The caller guarantees |q| = 1.
  static SE3d FromUnitQuaternion(const Quat& q, const Vec3& p) {
    SE3d T;
    T.q_ = q;
    T.p_ = p;
    return T;
  }
  static SE3d Translation(const Vec3& p) { return SE3d(Quat::Identity(), p); }
  static SE3d Rotation(const Quat& q) { return SE3d(q, Vec3::Zero()); }

  const Quat& q() const { return q_; }
  const Vec3& p() const { return p_; }
  Mat3 R() const { return q_.toRotationMatrix(); }
  void set_q(const Quat& q) { q_ = q.normalized(); }
  void set_p(const Vec3& p) { p_ = p; }

  Mat4 matrix() const {
    Mat4 T = Mat4::Identity();
    T.block<3, 3>(0, 0) = R();
    T.block<3, 1>(0, 3) = p_;
    return T;
  }
  Mat3 rotationMatrix() const { return R(); }

  SE3d inverse() const {
    const Quat qi = q_.conjugate();
    return SE3d(qi, -(qi * p_));
  }
  SE3d operator*(const SE3d& o) const { return SE3d(q_ * o.q_, q_ * o.p_ + p_); }
  Vec3 operator*(const Vec3& x) const { return q_ * x + p_; }

  /// 6x6 adjoint for the [rho; phi] tangent: Exp(Ad(T) xi) = T Exp(xi) T^-1.
  Mat6 Adjoint() const {
    Mat6 A = Mat6::Zero();
    const Mat3 Rm = R();
    A.block<3, 3>(0, 0) = Rm;
    A.block<3, 3>(0, 3) = Skew(p_) * Rm;
    A.block<3, 3>(3, 3) = Rm;
    return A;
  }

  /// Exp of a tangent [rho; phi].
  static SE3d Exp(const Vec6& xi) {
    const Vec3 rho = xi.head<3>();
    const Vec3 phi = xi.tail<3>();
    return SE3d(ExpQuat(phi), LeftJacobianSO3(phi) * rho);
  }
  /// Log to a tangent [rho; phi].
  Vec6 Log() const {
    const Vec3 phi = LogQuat(q_);
    Vec6 xi;
    xi.head<3>() = LeftJacobianSO3(phi).inverse() * p_;
    xi.tail<3>() = phi;
    return xi;
  }

  bool isApprox(const SE3d& o, double tol = 1e-9) const {
    return (p_ - o.p_).norm() <= tol && q_.angularDistance(o.q_) <= tol;
  }

 private:
  Quat q_;
  Vec3 p_;
};

/// Similarity transform T_a_b = (s, R_a_b, p_a_b):  p_a = s * R_a_b * p_b + p_a_b.
/// Used for T_map_world, the session's alignment to the prior map.
class Sim3d {
 public:
  Sim3d() : s_(1.0), q_(Quat::Identity()), p_(Vec3::Zero()) {}
  Sim3d(double s, const Quat& q, const Vec3& p) : s_(s), q_(q.normalized()), p_(p) {}
  explicit Sim3d(const SE3d& T) : s_(1.0), q_(T.q()), p_(T.p()) {}

  static Sim3d Identity() { return Sim3d(); }

  double scale() const { return s_; }
  const Quat& q() const { return q_; }
  const Vec3& p() const { return p_; }
  Mat3 R() const { return q_.toRotationMatrix(); }

  Sim3d inverse() const {
    const Quat qi = q_.conjugate();
    return Sim3d(1.0 / s_, qi, -(qi * p_) / s_);
  }
  Sim3d operator*(const Sim3d& o) const {
    return Sim3d(s_ * o.s_, q_ * o.q_, s_ * (q_ * o.p_) + p_);
  }
  Vec3 operator*(const Vec3& x) const { return s_ * (q_ * x) + p_; }

  /// Maps a rigid pose T_b_c into frame a: the result has the rotation
  /// R_a_b R_b_c and the origin s R_a_b p_b_c + p_a_b, i.e. the camera pose in
  /// the (scaled) target frame. The scale applies to positions only.
  SE3d operator*(const SE3d& T_b_c) const { return SE3d(q_ * T_b_c.q(), (*this) * T_b_c.p()); }

  Mat4 matrix() const {
    Mat4 T = Mat4::Identity();
    T.block<3, 3>(0, 0) = s_ * R();
    T.block<3, 1>(0, 3) = p_;
    return T;
  }

 private:
  double s_;
  Quat q_;
  Vec3 p_;
};

/// Geodesic interpolation on SE(3) with the rotation and translation
/// interpolated separately (slerp + lerp): alpha = 0 gives a, 1 gives b.
inline SE3d Interpolate(const SE3d& a, const SE3d& b, double alpha) {
  return SE3d(a.q().slerp(alpha, b.q()), (1.0 - alpha) * a.p() + alpha * b.p());
}

/// Quaternion from components in wire/disk order (x, y, z, w).
inline Quat QuatFromXYZW(double x, double y, double z, double w) {
  return Quat(w, x, y, z).normalized();
}

/// Angle of the rotation between two orientations, in radians.
inline double AngularDistance(const Quat& a, const Quat& b) { return a.angularDistance(b); }

/// Re-orthonormalize a near-rotation matrix (polar decomposition via SVD).
Mat3 NearestRotation(const Mat3& M);

}  // namespace nerfvins
