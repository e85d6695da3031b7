// Continuous-time trajectory for the simulator: a uniform cumulative cubic
// B-spline on SO(3) x R^3, fitted to a sampled trajectory (TUM poses).
//
// Representation ("split" spline)
// -------------------------------
// The class is called SE3Spline because it represents a trajectory in SE(3),
// but rotation and translation are two separate cumulative cubic B-splines:
// one on SO(3) with control rotations R_k, one on R^3 with control points p_k,
// sharing the same uniform knots. We chose the split form over a spline on
// SE(3) itself because (Sommer et al., "Efficient Derivative Computation for
// Cumulative B-Splines on Lie Groups", CVPR 2020; Ovren & Forssen,
// "Trajectory representation and landmark projection for continuous-time
// structure from motion", IJRR 2019, compare the two):
//   * the world-frame velocity and acceleration the IMU needs are then the
//     plain (linear) derivatives of the R^3 spline, exactly, with no coupling
//     of translation to rotation through the SE(3) left Jacobian. An SE(3)
//     spline moves the body origin along screw (helical) paths between
//     control points when the device translates while rotating, so the
//     position path -- and the accelerometer signal derived from it --
//     would depend on the rotation; a hand-held trajectory sampled as
//     positions + orientations is not a screw motion;
//   * the position fit is a linear least-squares problem (no iterations), and
//     only the rotation fit is non-linear;
//   * evaluating it costs about half as much.
//
// Cumulative cubic B-spline (Kim et al., SIGGRAPH 1995; Sommer et al. 2020):
// with knot spacing dt, segment s = floor((t - t0) / dt) and u = (t - t0)/dt - s
// in [0, 1], the control points s .. s+3 define
//
//     R(t) = R_s * prod_{j=1..3} Exp(lambda_j(u) d_j),   d_j = Log(R_{s+j-1}^T R_{s+j})
//     p(t) = p_s + sum_{j=1..3} lambda_j(u) (p_{s+j} - p_{s+j-1})
//
// with the cumulative basis
//     lambda_1 = (5 + 3u - 3u^2 + u^3) / 6
//     lambda_2 = (1 + 3u + 3u^2 - 2u^3) / 6
//     lambda_3 = u^3 / 6.
// Body angular velocity (R^T dR/dt = [omega]_x) and acceleration follow the
// recursion of Sommer et al. 2020 (derived by differentiating the product),
// with A_j = Exp(lambda_j d_j):
//     omega_1 = lambda_1' d_1,        omega_j = A_j^T omega_{j-1} + lambda_j' d_j
//     alpha_1 = lambda_1'' d_1,       alpha_j = A_j^T alpha_{j-1}
//                                              + (A_j^T omega_{j-1}) x (lambda_j' d_j)
//                                              + lambda_j'' d_j
// (' = d/dt, i.e. d/du / dt). Everything is C2 in time: the position,
// velocity and acceleration and the rotation, angular velocity and angular
// acceleration are continuous, so IMU samples are exact derivatives of the
// same continuous trajectory that the camera poses sample.
//
// Time is in seconds on whatever axis the caller chose (the simulator uses
// seconds since the first TUM pose). The spline is valid on [t_min, t_max],
// which for a fitted spline is exactly the time span of the fitted poses.
#pragma once

#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::sim {

/// Gravity in the world frame (z up): g = (0, 0, -9.81) m/s^2.
inline Vec3 GravityWorld() { return Vec3(0.0, 0.0, -9.81); }

/// The spline state at one time. `body` is the frame the spline moves (the
/// IMU for the simulator).
struct SplineState {
  double t_s = 0.0;
  SE3d T_world_body;                        ///< pose of body in world
  Vec3 omega_body = Vec3::Zero();           ///< angular velocity of body wrt world, in body, rad/s
  Vec3 alpha_body = Vec3::Zero();           ///< d(omega_body)/dt, in body, rad/s^2
  Vec3 v_world = Vec3::Zero();              ///< velocity of body origin in world, m/s
  Vec3 a_world = Vec3::Zero();              ///< acceleration of body origin in world, m/s^2
  Vec3 specific_force_body = Vec3::Zero();  ///< R_world_body^T (a_world - g), m/s^2
};

/// How a spline is fitted to sampled poses.
struct SplineFitOptions {
  /// Requested knot spacing in seconds, (0, 1]. The actual spacing is adjusted
  /// (by less than half a spacing over the whole trajectory) so that the knots
  /// span the poses exactly: the first pose is at the first knot and the last
  /// pose at the last. 0.05 s was chosen by measurement on the AR-table
  /// trajectories (see tools/sim/README.md): it follows the hand-held motion
  /// to ~1 mm / ~0.1 deg RMS without fitting the motion-capture jitter.
  double knot_spacing_s = 0.05;
  /// Gauss-Newton / Levenberg-Marquardt iterations of the rotation fit, >= 1.
  int max_iterations = 30;
  /// Stop when the relative decrease of the rotation cost is below this, > 0.
  double function_tolerance = 1e-12;

  Status Validate() const;
};

/// How well a fitted spline follows the poses it was fitted to.
struct SplineFitReport {
  int num_poses = 0;
  int num_control_points = 0;
  double knot_spacing_s = 0.0;  ///< the actual (adjusted) spacing
  double rms_position_m = 0.0;  ///< RMS of |p_spline(t_i) - p_i|
  double max_position_m = 0.0;
  double rms_rotation_deg = 0.0;  ///< RMS of the angle of R_i^T R_spline(t_i)
  double max_rotation_deg = 0.0;
  int rotation_iterations = 0;
};

class SE3Spline {
 public:
  SE3Spline() = default;

  /// A spline with control points k = 0..N-1 (N >= 4) at uniform spacing dt,
  /// starting at t0. It is valid on [t0, t0 + (N - 3) dt], or on the narrower
  /// [t_min, t_max] when given (t0 <= t_min < t_max <= t0 + (N-3) dt).
  static Result<SE3Spline> Create(double t0_s, double dt_s, std::vector<Quat> rotations,
                                  std::vector<Vec3> positions, double t_min_s = -1e300,
                                  double t_max_s = 1e300);

  /// Least-squares fit to `poses` (strictly increasing times, >= 4 poses,
  /// spanning at least 3 knot spacings). Positions: linear least squares on
  /// the control points. Rotations: Levenberg-Marquardt on the control
  /// rotations (right perturbations R_k Exp(delta_k)) minimizing
  /// sum_i |Log(R_i^T R(t_i))|^2, initialized from the poses at the knots.
  static Result<SE3Spline> Fit(const std::vector<StampedPose>& poses,
                               const SplineFitOptions& options = {},
                               SplineFitReport* report = nullptr);

  double t_min() const { return t_min_; }
  double t_max() const { return t_max_; }
  double knot_spacing() const { return dt_; }
  int num_control_points() const { return static_cast<int>(rotations_.size()); }
  bool InRange(double t_s) const { return t_s >= t_min_ && t_s <= t_max_; }

  /// Pose and derivatives at t. OUT_OF_RANGE outside [t_min, t_max].
  Result<SplineState> Evaluate(double t_s) const;
  /// Pose only (cheaper). OUT_OF_RANGE outside [t_min, t_max].
  Result<SE3d> Pose(double t_s) const;

  /// Fit residuals of this spline against `poses` (those inside the range).
  SplineFitReport Residuals(const std::vector<StampedPose>& poses) const;

 private:
  // Segment index and u in [0, 1] of time t (t in range).
  void Locate(double t_s, int* segment, double* u) const;
  Quat RotationAt(int segment, double u) const;
  Vec3 PositionAt(int segment, double u) const;

  double t0_ = 0.0;
  double dt_ = 1.0;
  double t_min_ = 0.0;
  double t_max_ = 0.0;
  std::vector<Quat> rotations_;
  std::vector<Vec3> positions_;
};

}  // namespace nerfvins::sim
