// The MSCKF filter state: IMU state, a sliding window of clones, SLAM
// features, optional camera-IMU calibration, and the joint error-state
// covariance with a small registry of state variables (id, offset, size).
//
// Frames (DESIGN.md "Frames"): `world` is gravity aligned (z up,
// g = (0, 0, -9.81)); `imu` the body; `cam` OpenCV axes. T_a_b maps
// b-coordinates to a.
//
// ERROR-STATE CONVENTION (every Jacobian of this library uses it):
//
//   orientation   R_world_imu = R^_world_imu * Exp(dtheta)   dtheta in imu, rad
//                 (local / right perturbation; the same for clones)
//   position      p_world_imu = p^_world_imu + dp            world, m
//   velocity      v_world_imu = v^_world_imu + dv            world, m/s
//   gyro bias     b_g = b^_g + db_g                          rad/s
//   accel bias    b_a = b^_a + db_a                          m/s^2
//   extrinsic     R_imu_cam = R^_imu_cam * Exp(dtheta_c)     dtheta_c in cam, rad
//                 p_imu_cam = p^_imu_cam + dp_c              imu, m
//   time offset   t_d = t^_d + dt_d                          s  (t_imu = t_cam + t_d)
//   SLAM feature  f = f^ + df, f = (alpha, beta, rho): anchored inverse depth,
//                 p_anchorcam_f = (alpha, beta, 1) / rho in the camera frame of
//                 the anchor clone.
//
// Block layouts:
//   IMU   (15): [dtheta 0:3 | dp 3:6 | dv 6:9 | db_g 9:12 | db_a 12:15]
//   clone  (6): [dtheta 0:3 | dp 3:6]  (the pose of the imu at the clone time)
//   SLAM   (3): [dalpha, dbeta, drho]
//   extrinsic (6): [dtheta_c 0:3 | dp_c 3:6];  time offset (1).
// So the 6x6 pose covariance of the output, P.block<6,6>(0,0) of the IMU
// block, is ordered [orientation, position] with exactly the convention of the
// evaluator (tools/eval) and of ov_eval's TUM covariance columns.
//
// Variables are stored in the covariance in insertion order; marginalization
// removes rows/columns and shifts the offsets of the later variables.
//
// First-estimate Jacobians (Huang, Mourikis & Roumeliotis 2010, "Observability-
// based rules for designing consistent EKF SLAM estimators"): every pose-like
// variable keeps a copy of its first estimate (`*_fej`). The IMU's first
// estimate is the value right after each propagation (x_{k|k-1}); a clone's is
// its value when it was cloned; a SLAM feature's is its value at
// initialization. Jacobians use them when FEJ is on; residuals always use the
// current estimate.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/frontend/feature_database.h"

namespace nerfvins::estimator {

using Vec15 = Eigen::Matrix<double, 15, 1>;
using Mat15 = Eigen::Matrix<double, 15, 15>;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Gravity in the world frame (DESIGN.md): g = (0, 0, -kGravity).
constexpr double kGravity = 9.81;

enum class VarType : uint8_t {
  kImu = 0,
  kClone = 1,
  kSlamFeature = 2,
  kExtrinsic = 3,
  kTimeOffset = 4
};
const char* VarTypeName(VarType type);

/// One block of the error state.
struct StateVariable {
  VarType type = VarType::kImu;
  int64_t id = 0;  ///< clone: camera stamp (ns); SLAM: feature id; others 0
  int offset = 0;  ///< first row/column in the covariance
  int size = 0;
};

/// Mean of the IMU state (see the convention above).
struct ImuState {
  Mat3 R_world_imu = Mat3::Identity();
  Vec3 p_world_imu = Vec3::Zero();
  Vec3 v_world_imu = Vec3::Zero();
  Vec3 bias_gyro = Vec3::Zero();
  Vec3 bias_accel = Vec3::Zero();
};

/// A stochastic clone: the imu pose at the (imu-clock) time of one image.
struct Clone {
  int64_t t_cam_ns = 0;  ///< the image stamp (camera clock); the registry id
  double t_imu_s = 0;    ///< imu-clock time the pose was cloned at (s since epoch)
  Mat3 R_world_imu = Mat3::Identity();
  Vec3 p_world_imu = Vec3::Zero();
  Mat3 R_world_imu_fej = Mat3::Identity();
  Vec3 p_world_imu_fej = Vec3::Zero();
  /// Angular rate (imu, bias-corrected) and world velocity at cloning; they
  /// give the clone's sensitivity to the time offset.
  Vec3 omega_imu = Vec3::Zero();
  Vec3 v_world_imu = Vec3::Zero();
};

/// A SLAM feature in anchored inverse depth.
struct SlamFeature {
  FeatureId id = 0;
  int64_t anchor_t_ns = 0;  ///< stamp of the anchor clone
  Vec3 f = Vec3(0, 0, 1);   ///< (alpha, beta, rho)
  Vec3 f_fej = Vec3(0, 0, 1);
  int64_t last_seen_t_ns = 0;
  int num_updates = 0;
  int consecutive_rejections = 0;
};

/// A Jacobian block on one existing variable: d x_new / d x_var.
struct VarJacobian {
  VarType type = VarType::kImu;
  int64_t id = 0;
  MatrixXd J;
};

/// The full filter state. Thread-compatible (one caller at a time).
class State {
 public:
  State() = default;

  // ---- mean --------------------------------------------------------------
  ImuState imu;
  ImuState imu_fej;
  double t_imu_s = 0;  ///< time of the IMU state, imu clock, s since `epoch_ns`
  int64_t epoch_ns = 0;
  std::map<int64_t, Clone> clones;        ///< by camera stamp, oldest first
  std::map<FeatureId, SlamFeature> slam;  ///< by feature id
  Mat3 R_imu_cam = Mat3::Identity();
  Vec3 p_imu_cam = Vec3::Zero();
  Mat3 R_imu_cam_fej = Mat3::Identity();
  Vec3 p_imu_cam_fej = Vec3::Zero();
  double time_offset_s = 0;

  /// Seconds since epoch of an absolute ns stamp (exact to ~1e-16 relative).
  double ToSec(int64_t t_ns) const { return static_cast<double>(t_ns - epoch_ns) * 1e-9; }

  // ---- covariance and registry ---------------------------------------------
  const MatrixXd& P() const { return P_; }
  MatrixXd& mutable_P() { return P_; }
  int dim() const { return static_cast<int>(P_.rows()); }
  const std::vector<StateVariable>& variables() const { return vars_; }
  /// nullptr when absent.
  const StateVariable* Find(VarType type, int64_t id = 0) const;
  const StateVariable& imu_var() const { return vars_.front(); }

  /// Resets to an IMU-only state with the given 15x15 covariance (no clones,
  /// no features); `calibrate_*` add the extrinsic / time-offset blocks with
  /// the given prior covariances.
  Status Reset(const ImuState& imu_state, double t_imu_s, const Mat15& P_imu,
               bool calibrate_extrinsics, const Mat6& P_extrinsic, bool calibrate_time_offset,
               double var_time_offset);

  /// Appends a new variable x_new = sum_i J_i x_i + w, w ~ N(0, Q):
  ///     P_new,all = sum_i J_i P_i,all,   P_new,new = sum_ij J_i P_ij J_j^T + Q.
  /// The mean of the new variable is set by the caller (in clones / slam).
  /// Errors: an unknown variable in J, a size mismatch, or a duplicate id.
  Status AddVariable(VarType type, int64_t id, int size, const std::vector<VarJacobian>& J,
                     const MatrixXd& Q);

  /// A variable for AddVariables.
  struct NewVariable {
    VarType type = VarType::kSlamFeature;
    int64_t id = 0;
    int size = 0;
    std::vector<VarJacobian> J;  ///< on existing variables only
    MatrixXd Q;
  };
  /// AddVariable for several variables at once (one reallocation of P); the
  /// new variables are correlated through their Jacobians on the old state.
  Status AddVariables(const std::vector<NewVariable>& vars);

  /// Marginalizes a variable: removes its rows and columns (its mean must be
  /// erased by the caller). Errors when absent.
  Status RemoveVariable(VarType type, int64_t id);
  /// The same for several variables (one reallocation of P).
  Status RemoveVariables(const std::vector<std::pair<VarType, int64_t>>& keys);

  /// Replaces the error of variable (type, id) by a linear function of the
  /// state, dx_v' = sum_i J_i dx_i (J may include (type, id) itself):
  ///     P_v',all = sum_i J_i P_i,all,  P_v'v' = sum_ij J_i P_ij J_j^T.
  /// Used to re-anchor SLAM features.
  Status TransformVariable(VarType type, int64_t id, const std::vector<VarJacobian>& J);

  /// Applies a full error-state correction to every mean (see the convention).
  void Boxplus(const VectorXd& dx);

  /// EKF update r = H dx + n, n ~ N(0, R), with H given on a subset of
  /// variables (H's columns are the concatenation of `vars` in that order):
  ///     S = H P H^T + R,  K = P H^T S^-1,  dx = K r,  P <- P - K S K^T,
  /// the last in the symmetric form P - (L^-1 H P)^T (L^-1 H P) with S = L L^T,
  /// then symmetrized. Only the columns of P of the involved variables are
  /// read to form P H^T. Fails (state unchanged) if S is not positive
  /// definite or the result has a non-positive diagonal.
  Status EkfUpdate(const std::vector<const StateVariable*>& vars, const MatrixXd& H,
                   const VectorXd& r, const MatrixXd& R);
  /// The same with R = sigma^2 I (whitened systems use sigma = 1).
  Status EkfUpdateIsotropic(const std::vector<const StateVariable*>& vars, const MatrixXd& H,
                            const VectorXd& r, double sigma);

  /// The gain step shared by the updates, given PHt = P H^T (n x m) and
  /// S = H P H^T + R (m x m): dx = PHt S^-1 r, P <- P - PHt S^-1 PHt^T
  /// (symmetric form via the Cholesky factor of S). Same failure rules.
  Status ApplyUpdate(const MatrixXd& PHt, const MatrixXd& S, const VectorXd& r);

  /// H P H^T for H on a subset of variables (for chi^2 tests).
  MatrixXd ProjectCovariance(const std::vector<const StateVariable*>& vars,
                             const MatrixXd& H) const;

  /// Covariance of the listed variables (rows/cols in this order).
  MatrixXd MarginalCovariance(const std::vector<const StateVariable*>& vars) const;

  /// Whether every mean and P are finite and P's diagonal is positive.
  bool IsFinite() const;

 private:
  Status CheckJacobians(const std::vector<VarJacobian>& J, int rows,
                        std::vector<const StateVariable*>* vars) const;
  void RebuildOffsets();

  MatrixXd P_;
  std::vector<StateVariable> vars_;
};

/// Orthonormalizes a rotation that accumulated rounding (via the quaternion).
inline Mat3 Reorthonormalize(const Mat3& R) { return Quat(R).normalized().toRotationMatrix(); }

}  // namespace nerfvins::estimator
