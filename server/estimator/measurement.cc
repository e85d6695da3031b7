#include "server/estimator/measurement.h"

namespace nerfvins::estimator {

bool ProjectNormalized(const Vec3& p, Vec2* z, Mat23* J, double min_depth) {
  if (!(p.z() >= min_depth)) return false;
  const double iz = 1.0 / p.z();
  *z = Vec2(p.x() * iz, p.y() * iz);
  if (J) {
    *J << iz, 0.0, -p.x() * iz * iz, 0.0, iz, -p.y() * iz * iz;
  }
  return true;
}

Vec3 PointInCamera(const Mat3& R, const Vec3& p, const Mat3& R_ic, const Vec3& p_ic,
                   const Vec3& p_world, PointInCameraJacobians* J) {
  const Vec3 p_imu = R.transpose() * (p_world - p);
  const Vec3 p_cam = R_ic.transpose() * (p_imu - p_ic);
  if (J) {
    const Mat3 Rci = R_ic.transpose();
    J->d_theta = Rci * Skew(p_imu);
    J->d_pworld = Rci * R.transpose();
    J->d_p = -J->d_pworld;
    J->d_theta_c = Skew(p_cam);
    J->d_p_c = -Rci;
  }
  return p_cam;
}

Vec3 AnchoredToWorld(const Vec3& f, const Mat3& R_A, const Vec3& p_A, const Mat3& R_ic,
                     const Vec3& p_ic, AnchoredJacobians* J) {
  const double rho = f.z();
  const Vec3 p_ac = Vec3(f.x(), f.y(), 1.0) / rho;
  const Vec3 p_ai = R_ic * p_ac + p_ic;
  const Vec3 p_world = R_A * p_ai + p_A;
  if (J) {
    Mat3 d_pac_d_f;
    d_pac_d_f << 1.0 / rho, 0.0, -f.x() / (rho * rho), 0.0, 1.0 / rho, -f.y() / (rho * rho), 0.0,
        0.0, -1.0 / (rho * rho);
    J->d_f = R_A * R_ic * d_pac_d_f;
    J->d_theta_a = -R_A * Skew(p_ai);
    J->d_p_a = Mat3::Identity();
    J->d_theta_c = -R_A * R_ic * Skew(p_ac);
    J->d_p_c = R_A;
  }
  return p_world;
}

Vec3 WorldToAnchored(const Vec3& p_world, const Mat3& R_A, const Vec3& p_A, const Mat3& R_ic,
                     const Vec3& p_ic) {
  const Vec3 p_ac = R_ic.transpose() * (R_A.transpose() * (p_world - p_A) - p_ic);
  return Vec3(p_ac.x() / p_ac.z(), p_ac.y() / p_ac.z(), 1.0 / p_ac.z());
}

Mat3 InverseDepthJacobian(const Vec3& p) {
  const double iz = 1.0 / p.z();
  Mat3 J;
  J << iz, 0.0, -p.x() * iz * iz, 0.0, iz, -p.y() * iz * iz, 0.0, 0.0, -iz * iz;
  return J;
}

}  // namespace nerfvins::estimator
