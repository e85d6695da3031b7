// IMU propagation of the mean (RK4) and of the error-state covariance.
//
// Continuous-time model (Trawny & Roumeliotis 2005, "Indirect Kalman filter
// for 3D attitude estimation"; Mourikis & Roumeliotis 2007, sec. III-A; with
// the Hamilton / right-perturbation convention of state.h):
//
//   R' = R [w_m - b_g - n_g]x          p' = v
//   v' = R (a_m - b_a - n_a) + g        b_g' = n_wg,  b_a' = n_wa
//
// with g = (0, 0, -9.81). Error-state dynamics (dtheta in imu):
//
//   dtheta' = -[w^]x dtheta - db_g - n_g
//   dv'     = -R^ [a^]x dtheta - R^ db_a - R^ n_a,      dp' = dv
//
// MEAN. Between two consecutive knots (IMU stamps, plus the two interval ends,
// where the measurements are linearly interpolated) the bias-corrected rates
// vary linearly; one classical RK4 step integrates (q, p, v):
//   stage rates w_1 = w(0), w_2 = w_3 = w(h/2), w_4 = w(h), the same for a.
//   Quaternion stages (q' = 1/2 q (x) (0, w) is linear in q, so they are
//   relative to the start orientation): m_1 = 1, k_i = 1/2 m_i (x) (0, w_i),
//   m_2 = 1 + h/2 k_1, m_3 = 1 + h/2 k_2, m_4 = 1 + h k_3,
//   dR = R(normalize(1 + h/6 (k_1 + 2 k_2 + 2 k_3 + k_4))).
//   With s_i = R(normalize(m_i)) a_i:
//   v_1 = v_0 + g h + R_0 dv,   dv = h/6 (s_1 + 2 s_2 + 2 s_3 + s_4)
//   p_1 = p_0 + v_0 h + g h^2/2 + R_0 dp,   dp = h^2/6 (s_1 + s_2 + s_3)
//   (this is exactly RK4 on (q, p, v); the gravity terms integrate exactly).
//
// STATE TRANSITION. Composing the steps in the frame of the interval start
// gives "preintegrated" A = R_0^T R_1, V, P (no gravity) and their exact
// derivatives with respect to the biases (the stage quaternions are
// differentiated through the normalization), so Phi is the exact Jacobian of
// the RK4 map on the manifold:
//
//   Phi_tt = R_1^T R_0             Phi_tbg = dA/dbg (right tangent)
//   Phi_vt = -[v_1 - v_0 - g T]x R_0      Phi_vbg = R_0 dV/dbg, Phi_vba = R_0 dV/dba
//   Phi_pt = -[p_1 - p_0 - v_0 T - g T^2/2]x R_0
//   Phi_pv = T I,  Phi_pbg = R_0 dP/dbg,  Phi_pba = R_0 dP/dba,  biases I.
//
// With FEJ (Huang et al. 2010; Li & Mourikis 2013, sec. IV) the start values
// R_0, p_0, v_0 in these expressions are the first estimates (the values the
// previous propagation produced) and R_1, p_1, v_1 the new propagated mean;
// this keeps the unobservable directions (global position and yaw) in the
// nullspace of the observability matrix.
//
// NOISE. With the isotropic continuous densities of ImuNoise (Kalibr), the
// noise input D = G Qc G^T = diag(sg^2 I, 0, sa^2 I, swg^2 I, swa^2 I) (the
// rotations drop out) and per step Q_k = h/2 (Phi_k D Phi_k^T + D)
// (trapezoid rule of Q = int Phi(t,s) D Phi(t,s)^T ds), accumulated as
// Q <- Phi_k Q Phi_k^T + Q_k over the steps.
#pragma once

#include <deque>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/estimator/state.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

/// IMU measurement at a knot (raw, not bias-corrected). t in s since epoch.
struct ImuKnot {
  double t = 0;
  Vec3 gyro = Vec3::Zero();
  Vec3 accel = Vec3::Zero();
};

/// Knots covering [t_from, t_to] (s since epoch_ns): t_from, every sample
/// strictly inside, t_to; the ends linearly interpolated between their
/// bracketing samples. Beyond the last sample the last measurement is held for
/// at most `max_extrapolation_s`. Errors (OUT_OF_RANGE) name the times when the
/// buffer does not cover the interval. t_to < t_from is INVALID_ARGUMENT.
Result<std::vector<ImuKnot>> SelectImuKnots(const std::deque<ImuSample>& buffer, int64_t epoch_ns,
                                            double t_from, double t_to, double max_extrapolation_s);

/// Result of propagating over a list of knots.
struct Propagation {
  ImuState x;                     ///< mean at the last knot
  Mat15 Phi = Mat15::Identity();  ///< error-state transition (see the file comment)
  Mat15 Q = Mat15::Zero();        ///< discrete noise covariance
  Vec3 omega_end = Vec3::Zero();  ///< bias-corrected angular rate at the end (imu)
  Vec3 accel_end = Vec3::Zero();  ///< bias-corrected specific force at the end (imu)
};

/// Mean only (for IMU-rate prediction).
ImuState PropagateMean(const ImuState& x, const std::vector<ImuKnot>& knots,
                       double gravity = kGravity);

/// Mean, Phi and Q. When `x_fej` is given, Phi is evaluated at the first
/// estimates (see the file comment); otherwise at `x`.
Propagation PropagateWithCovariance(const ImuState& x, const ImuState* x_fej,
                                    const std::vector<ImuKnot>& knots, const ImuNoise& noise,
                                    double gravity = kGravity);

/// P_II <- Phi P_II Phi^T + Q, P_I,rest <- Phi P_I,rest (and symmetric).
void PropagateCovariance(const Mat15& Phi, const Mat15& Q, MatrixXd* P);

// ---- building blocks (exposed for tests) ----------------------------------

/// One RK4 step of length h in the frame of its start (see the file comment):
/// dR, dv, dp and their derivatives with respect to b_g and b_a (right tangent
/// for dR). Inputs are bias-corrected rates at the step ends.
struct Rk4Step {
  Mat3 dR = Mat3::Identity();
  Vec3 dv = Vec3::Zero();
  Vec3 dp = Vec3::Zero();
  Mat3 dR_dbg = Mat3::Zero();
  Mat3 dv_dbg = Mat3::Zero();
  Mat3 dv_dba = Mat3::Zero();
  Mat3 dp_dbg = Mat3::Zero();
  Mat3 dp_dba = Mat3::Zero();
};
Rk4Step ComputeRk4Step(const Vec3& w0, const Vec3& w1, const Vec3& a0, const Vec3& a1, double h,
                       bool with_jacobians);

}  // namespace nerfvins::estimator
