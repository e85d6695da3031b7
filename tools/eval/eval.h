// Trajectory evaluation: time association, alignment, ATE / RPE / NEES /
// recall. The library behind `nerfvins-eval` and the paper benchmark.
//
// Frames and conventions (nerfvins/sdk/lie.h):
//  * A trajectory is a list of StampedPose with T_world_body; the estimate
//    lives in its own world frame `est`, the ground truth in `gt`.
//  * Alignment finds T_gt_est, a Sim(3) (scale 1 except for kSim3), that maps
//    estimate positions into the ground-truth frame:
//        p_gt ~= s R_gt_est p_est + p_gt_est,     R'_est = R_gt_est R_est.
//    The aligned estimate pose is T_gt_est * T_est_body (Sim3d * SE3d: the
//    scale acts on positions only).
//
// Per-pose errors, after alignment (primes mark the aligned estimate):
//  * Orientation: the local (right, body-frame) perturbation
//        R_gt = R'_est Exp(dtheta),     dtheta = Log(R'_est^T R_gt)  [rad, body],
//    reported as |dtheta| in degrees.
//  * Position: e_p = p_gt - p'_est  [m, gt world], reported as |e_p| in cm.
//
// NEES (normalized estimation error squared; Bar-Shalom et al. 2001, ch. 5.4):
//  * The estimate's covariance columns are the ov_eval order: the upper
//    triangle of the 3x3 orientation covariance (xx xy xz yy yz zz), then the
//    upper triangle of the 3x3 position covariance. StampedPose carries them as
//    cov_rotation / cov_position (server/sensor/types.h).
//  * cov_rotation is the covariance of dtheta above (body frame), so it is
//    invariant to a world alignment and is used as is.
//  * cov_position is the covariance of e_p in the estimate's world frame; it
//    is rotated (and, for sim3, scaled) into the aligned frame consistently with
//    the positions:  P' = s^2 R_gt_est P R_gt_est^T.
//  * NEES_ori = dtheta^T P_rot^-1 dtheta and NEES_pos = e_p^T P'^-1 e_p, each
//    3-DoF (expected value 3 for a consistent estimator), averaged over poses.
//    The alignment's own uncertainty is not accounted for (it is small when
//    many poses are aligned).
//
// RPE (relative pose error by travelled distance; Geiger et al. 2012 / Zhang &
// Scaramuzza 2018): for every start pose i and segment length L, the end pose
// j is the first pose after i whose ground-truth travelled distance from i is
// >= L. With dT_gt = T_gt_i^-1 T_gt_j and dT_est = T'_est_i^-1 T'_est_j,
// the error is E = dT_est^-1 dT_gt: translation |E.p| = |dp_gt - dp_est| (cm),
// rotation angle(E.R) (deg). The relative motion is invariant to an SE(3)
// alignment; under sim3 it uses the aligned (rescaled) estimate.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::eval {

/// How the estimate is aligned to the ground truth before the errors.
enum class AlignMode {
  kPosYaw,  ///< 4-DoF: rotation about world z + translation (VIO gauge; default)
  kSE3,     ///< 6-DoF rigid, Umeyama without scale
  kSim3,    ///< 7-DoF similarity, Umeyama with scale
  kNone,    ///< identity: both trajectories are already in one frame
};

/// "posyaw" | "se3" | "sim3" | "none".
const char* AlignModeName(AlignMode mode);
/// Parses the names AlignModeName writes (case-sensitive).
Result<AlignMode> ParseAlignMode(const std::string& name);
/// Parses "1,2,4,8,16" into {1,2,4,8,16}; every entry must be a finite number.
/// The error names the offending entry. Range rules are EvalOptions::Validate's.
Result<std::vector<double>> ParseNumberList(const std::string& text);

struct EvalOptions {
  /// Alignment applied to the estimate before computing errors.
  AlignMode align = AlignMode::kPosYaw;
  /// Association tolerance in seconds: an estimate is matched to the nearest
  /// ground-truth stamp when |t_est - t_gt| <= max_dt_s. Must be > 0.
  double max_dt_s = 0.01;
  /// RPE segment lengths in metres of ground-truth travelled distance; each
  /// > 0, no duplicates. Empty: no RPE.
  std::vector<double> rpe_segments_m = {1.0, 2.0, 4.0, 8.0, 16.0};
  /// Recall thresholds on the position error in cm; each > 0.
  std::vector<double> recall_thresholds_cm = {1.0, 2.5, 5.0, 7.5, 10.0, 20.0};
  /// Label of the estimate in tables, JSON and plots.
  std::string name = "estimate";

  /// Names the field and the rule broken ("eval.max_dt_s must be > 0, got -1").
  Status Validate() const;
};

// ---- Association ------------------------------------------------------------

/// The estimate poses that found a ground-truth partner, in estimate time
/// order, with their partners (gt[i] pairs with est[i]).
struct Association {
  std::vector<StampedPose> est;
  std::vector<StampedPose> gt;
  size_t num_est_input = 0;  ///< estimate poses given
  size_t num_gt_input = 0;   ///< ground-truth poses given
  size_t num_unmatched = 0;  ///< estimates with no ground truth within max_dt_s
  double max_abs_dt_s = 0;   ///< largest |t_est - t_gt| among the matched pairs
};

/// Matches every estimate (sorted by time first) to the ground-truth pose with
/// the nearest stamp (ties: the earlier one) when within max_dt_s. Several
/// estimates may share one ground-truth pose. Errors: empty input, non-finite
/// stamps (naming the index), max_dt_s <= 0, or no pair at all.
Result<Association> AssociateByTime(const std::vector<StampedPose>& est,
                                    const std::vector<StampedPose>& gt, double max_dt_s);

// ---- Alignment --------------------------------------------------------------

/// Umeyama (1991), "Least-squares estimation of transformation parameters
/// between two point patterns", eqs. (40)-(42): the T_dst_src minimizing
///     sum_i |dst_i - (s R src_i + t)|^2,
/// with s = 1 when !with_scale. Uses Eigen::umeyama. Errors: size mismatch,
/// fewer than 3 points, all points of src or dst identical, or collinear points
/// (the rotation about the line is then not determined).
Result<Sim3d> AlignUmeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                           bool with_scale);

/// 4-DoF alignment: the rotation about world z (yaw) and translation minimizing
///     sum_i |dst_i - (Rz(yaw) src_i + t)|^2.
/// Closed form: with centred positions a_i = src_i - mean(src),
/// b_i = dst_i - mean(dst), yaw = atan2(sum (a_x b_y - a_y b_x),
/// sum (a_x b_x + a_y b_y)) and t = mean(dst) - Rz(yaw) mean(src).
/// Errors: size mismatch, no point, or yaw not determined (all horizontal
/// positions identical in src or dst, or uncorrelated).
Result<Sim3d> AlignPositionYaw(const std::vector<Vec3>& src, const std::vector<Vec3>& dst);

/// Dispatches on mode with the positions of associated pose lists (est[i]
/// pairs with gt[i]); returns T_gt_est. kNone gives the identity.
Result<Sim3d> AlignTrajectories(const std::vector<StampedPose>& est,
                                const std::vector<StampedPose>& gt, AlignMode mode);

// ---- Metrics ----------------------------------------------------------------

/// Summary of a list of non-negative errors. All NaN when count == 0.
struct ErrorStats {
  size_t count = 0;
  double rmse = 0;
  double mean = 0;
  double median = 0;  ///< mean of the two middle values for an even count
  double max = 0;
};
ErrorStats ComputeErrorStats(const std::vector<double>& values);

/// Percentage (0..100) of values <= each threshold. Empty values give 0.
std::vector<double> RecallPercent(const std::vector<double>& values,
                                  const std::vector<double>& thresholds);

/// RPE of one segment length, with the per-segment samples (for boxplots).
struct RpeSegment {
  double length_m = 0;
  ErrorStats trans_cm;               ///< |dp_gt - dp_est|
  ErrorStats rot_deg;                ///< angle of dR_est^T dR_gt
  std::vector<double> start_t_s;     ///< stamp of each segment's start pose
  std::vector<double> trans_err_cm;  ///< one entry per segment
  std::vector<double> rot_err_deg;   ///< one entry per segment
};

struct NeesSummary {
  size_t count_ori = 0;  ///< poses with an orientation covariance used
  size_t count_pos = 0;  ///< poses with a position covariance used
  size_t skipped = 0;    ///< covariances present but not positive definite
  double mean_ori = 0;   ///< NaN when count_ori == 0
  double mean_pos = 0;   ///< NaN when count_pos == 0
  bool available() const { return count_ori > 0 || count_pos > 0; }
};

struct RecallPoint {
  double threshold_cm = 0;
  double percent = 0;
};

/// Everything EvaluateTrajectories measured.
struct EvalReport {
  std::string name;
  AlignMode align = AlignMode::kPosYaw;
  double max_dt_s = 0;

  // Association.
  size_t num_est = 0;         ///< estimate poses given
  size_t num_gt = 0;          ///< ground-truth poses given
  size_t num_associated = 0;  ///< pairs evaluated
  size_t num_unmatched = 0;   ///< estimates without ground truth within max_dt_s
  double max_abs_dt_s = 0;

  Sim3d T_gt_est;          ///< the alignment applied to the estimate
  double duration_s = 0;   ///< last - first associated stamp
  double gt_length_m = 0;  ///< ground-truth travelled distance over the associated poses

  ErrorStats ate_rot_deg;
  ErrorStats ate_trans_cm;
  std::vector<RpeSegment> rpe;  ///< one per EvalOptions::rpe_segments_m, same order
  NeesSummary nees;
  std::vector<RecallPoint> recall;

  // Per associated pose, in time order.
  std::vector<double> t_s;
  std::vector<double> trans_err_cm;
  std::vector<double> rot_err_deg;
  std::vector<double> nees_ori;     ///< NaN where no (usable) covariance
  std::vector<double> nees_pos;     ///< NaN where no (usable) covariance
  std::vector<Vec3> p_gt;           ///< ground-truth positions, m
  std::vector<Vec3> p_est_aligned;  ///< aligned estimate positions, m
};

/// Associates, aligns and measures. Errors: invalid options, empty inputs, no
/// association, too few / degenerate poses for the alignment, non-finite poses.
Result<EvalReport> EvaluateTrajectories(const std::vector<StampedPose>& est,
                                        const std::vector<StampedPose>& gt,
                                        const EvalOptions& options);

/// A human-readable multi-line table (association, alignment, ATE, RPE, NEES,
/// recall); ends with a newline. The ATE rows start with "ATE".
std::string FormatReport(const EvalReport& report);

/// All numbers, including the per-pose arrays and the RPE samples. NaN values
/// (empty statistics, missing NEES) are written as null.
nlohmann::json ToJson(const EvalReport& report);

/// Writes ToJson(report) (indented) to path. The error names the path.
Status WriteJson(const std::string& path, const EvalReport& report);

}  // namespace nerfvins::eval
