// Camera measurement models of the filter and their Jacobians, in the error
// convention of state.h.
//
// The filter measures undistorted normalized image coordinates
// z = (x/z, y/z) of p_cam (the front end undistorts; pixel noise sigma_px maps
// to sigma_px / f). A point p_world seen by a clone (R = R_world_imu,
// p = p_world_imu) through the extrinsics (R_ic = R_imu_cam, p_ic = p_imu_cam):
//
//     p_imu = R^T (p_world - p),    p_cam = R_ic^T (p_imu - p_ic),   z = pi(p_cam)
//
//     d pi / d p_cam = [1/Z 0 -X/Z^2; 0 1/Z -Y/Z^2]
//     d p_cam / d dtheta   = R_ic^T [p_imu]x        (R = R^ Exp(dtheta))
//     d p_cam / d dp       = -R_ic^T R^T
//     d p_cam / d p_world  = R_ic^T R^T
//     d p_cam / d dtheta_c = [p_cam]x                (R_ic = R^_ic Exp(dtheta_c))
//     d p_cam / d dp_c     = -R_ic^T
//
// Anchored inverse depth (SLAM features), f = (alpha, beta, rho) in the camera
// frame of the anchor clone (R_A, p_A):
//
//     p_anchorcam = (alpha, beta, 1) / rho
//     p_world = R_A (R_ic p_anchorcam + p_ic) + p_A
//     d p_world / d f        = R_A R_ic [1/rho 0 -alpha/rho^2; 0 1/rho -beta/rho^2; 0 0 -1/rho^2]
//     d p_world / d dtheta_A = -R_A [R_ic p_anchorcam + p_ic]x,   d p_world / d dp_A = I
//     d p_world / d dtheta_c = -R_A R_ic [p_anchorcam]x,           d p_world / d dp_c = R_A
//
// A fixed-pose ("rendered view") observation sees p_world from a known camera
// pose T_world_render that is not in the state: z = pi(R_wr^T (p_world - p_wr)),
// d z / d p_world = d pi R_wr^T.
#pragma once

#include <Eigen/Core>

#include "nerfvins/sdk/lie.h"

namespace nerfvins::estimator {

using Mat23 = Eigen::Matrix<double, 2, 3>;

/// z = (X/Z, Y/Z) and its Jacobian. False (outputs untouched) if Z < min_depth.
bool ProjectNormalized(const Vec3& p_cam, Vec2* z, Mat23* d_z_d_p = nullptr,
                       double min_depth = 1e-6);

struct PointInCameraJacobians {
  Mat3 d_theta;    ///< wrt the clone orientation error
  Mat3 d_p;        ///< wrt the clone position error
  Mat3 d_pworld;   ///< wrt the point
  Mat3 d_theta_c;  ///< wrt the extrinsic rotation error
  Mat3 d_p_c;      ///< wrt the extrinsic translation error
};

/// p_cam of p_world for a clone pose and extrinsics (see the file comment).
Vec3 PointInCamera(const Mat3& R_world_imu, const Vec3& p_world_imu, const Mat3& R_imu_cam,
                   const Vec3& p_imu_cam, const Vec3& p_world, PointInCameraJacobians* J = nullptr);

struct AnchoredJacobians {
  Mat3 d_f;        ///< wrt (alpha, beta, rho)
  Mat3 d_theta_a;  ///< wrt the anchor clone orientation error
  Mat3 d_p_a;      ///< wrt the anchor clone position error
  Mat3 d_theta_c;  ///< wrt the extrinsic rotation error
  Mat3 d_p_c;      ///< wrt the extrinsic translation error
};

/// p_world of an anchored inverse-depth feature.
Vec3 AnchoredToWorld(const Vec3& f, const Mat3& R_world_anchor, const Vec3& p_world_anchor,
                     const Mat3& R_imu_cam, const Vec3& p_imu_cam, AnchoredJacobians* J = nullptr);

/// Inverse of AnchoredToWorld (requires a positive depth in the anchor camera;
/// the caller checks).
Vec3 WorldToAnchored(const Vec3& p_world, const Mat3& R_world_anchor, const Vec3& p_world_anchor,
                     const Mat3& R_imu_cam, const Vec3& p_imu_cam);

/// d f / d p_anchorcam of f = (X/Z, Y/Z, 1/Z).
Mat3 InverseDepthJacobian(const Vec3& p_anchorcam);

}  // namespace nerfvins::estimator
