// Building blocks of the feature updates: the stacked, whitened measurement
// system of one point, the left-nullspace projection of its feature Jacobian,
// and measurement compression.
//
// For a point p_world observed by clones k (z_k, noise sigma_x, sigma_y in
// normalized coordinates) and by fixed-pose views j (z_j, covariance
// C_j = L_j L_j^T, pose T_world_render_j not in the state), the linearized
// residuals, whitened so the noise is N(0, I), are
//
//     r = W (z - h(x^, p^)) ~= H_x dx + H_f dp + n,   n ~ N(0, I)
//
// where clone rows have H_x on the clone (and extrinsics when calibrated)
// and fixed-pose rows have H_x = 0 and H_f = W d pi R_wr^T.
//
// Left-nullspace projection (Mourikis & Roumeliotis 2007, eq. 23-24): with
// the QR decomposition H_f = [Q1 Q2] [R1; 0], multiplying by Q2^T removes the
// feature, r_o = Q2^T r ~= Q2^T H_x dx + Q2^T n, and since Q2 has orthonormal
// columns the noise stays N(0, I). It is computed with Householder
// reflections (3 of them) applied in place, O(rows * cols). Fixed-pose rows
// are mixed with clone rows, so after the projection they constrain the
// clones absolutely.
//
// Compression (ibid. eq. 26-28): when the stacked system has more rows than
// columns, H = Q_H [T_H; 0] and only T_H (and the matching rows of Q_H^T r)
// are kept; the update is identical and costs O(cols^2) afterwards.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "server/estimator/frontend/feature_database.h"
#include "server/estimator/state.h"
#include "server/estimator/triangulation.h"

namespace nerfvins::estimator {

/// A bearing of a feature from a known camera pose that is not in the state
/// (e.g. a view rendered from the prior map).
struct FixedPoseObservation {
  SE3d T_world_cam;                    ///< pose of that camera (OpenCV axes) in world
  Vec2 z = Vec2::Zero();               ///< undistorted normalized coordinate in it
  Mat2 cov = Mat2::Identity() * 1e-6;  ///< covariance of z (normalized units^2)
};

/// Whitened linear system of one feature. H_x's columns are `vars` in order.
struct FeatureSystem {
  std::vector<const StateVariable*> vars;
  MatrixXd H_x;
  MatrixXd H_f;
  VectorXd r;
  int num_clone_rows = 0;
  int num_fixed_rows = 0;
};

/// Where the measurement Jacobians are evaluated.
///
///  * kCurrent: at the current estimates (the standard EKF). The gauge of
///    VIO (global position, yaw) then gains spurious information.
///  * kFirstEstimates: FEJ (Huang et al. 2010): every clone at its first
///    estimate, the point carried along with the newest observing clone.
///    Exact nullspace, but the first estimates of the clone positions
///    carry their later corrections as linearization errors, which show up
///    as overconfidence (measured: position NEES ~5.5-9 on the synthetic
///    consistency test vs ~2.5 otherwise).
///  * kObservabilityConstrained: at the current estimates, then each
///    feature's (projected) Jacobian is made orthogonal to the unobservable
///    directions N of the clones evaluated at their first estimates (the
///    directions the FEJ transition Phi preserves):
///        H <- H (I - N (N^T N)^-1 N^T),
///    N = [0 R_fej^T e_z; I -[p_fej]x e_z] per clone (3 translations + yaw),
///    zero on extrinsics and anchored features. The minimal change of H with
///    H N = 0 (Hesch et al. 2014, "Consistency analysis and improvement of
///    vision-aided inertial navigation", IEEE T-RO, sec. V). Not applied to
///    systems with fixed-pose (map) rows, which are meant to observe the gauge.
enum class JacobianMode { kCurrent = 0, kFirstEstimates = 1, kObservabilityConstrained = 2 };
const char* JacobianModeName(JacobianMode m);
Result<JacobianMode> ParseJacobianMode(const std::string& name);

/// Options that shape the linearization and the noise model of tracks.
///
/// Track noise. A frame-to-frame tracker (KLT) localizes a feature in each
/// image relative to the previous one, so its error is a random walk along
/// the track plus white noise: for the observations i, j = 0..n-1 of one
/// track (the first one of the track or of its remainder is the reference),
/// per image axis,
///     cov(e_i, e_j) = sigma^2 delta_ij + drift_sigma^2 min(i, j).
/// (Measured on the simulator's KLT tracks: the structure function
/// E[(e_{k+l} - e_k)^2] / 2 grows linearly, 0.013 px^2 per frame, with a
/// negligible white part.) The clone rows of a track are whitened with the
/// inverse Cholesky factor of this covariance, so the nullspace projection,
/// the chi^2 gate and the update see N(0, I) noise. drift_sigma = 0 gives the
/// usual independent white noise.
struct LinearizationOptions {
  JacobianMode mode = JacobianMode::kObservabilityConstrained;
  Vec2 sigma = Vec2(1.0 / 400.0, 1.0 / 400.0);  ///< white noise, normalized units
  Vec2 drift_sigma = Vec2::Zero();              ///< random walk per image, normalized units
  bool fej() const { return mode == JacobianMode::kFirstEstimates; }
};

/// The observability constraint of kObservabilityConstrained (see above) on
/// a Jacobian whose columns are `vars` (no-op in other modes).
void EnforceGaugeNullspace(const State& state, const std::vector<const StateVariable*>& vars,
                           const LinearizationOptions& options, MatrixXd* H);

/// Builds the system for a point p_world from the observations of `obs`
/// whose stamp is a clone of the state (others are skipped) and the fixed-pose
/// observations. The feature Jacobian is with respect to p_world. Returns
/// FAILED_PRECONDITION if the point is behind a camera.
Status BuildPointSystem(const State& state, const std::vector<FeatureObservation>& obs,
                        const std::vector<FixedPoseObservation>& fixed, const Vec3& p_world,
                        const LinearizationOptions& options, FeatureSystem* out);

/// Replaces (H_x, r) by their projection onto the left nullspace of H_f
/// (rows - 3 rows remain; rank of H_f assumed 3). H_f is consumed.
void NullspaceProject(MatrixXd* H_f, MatrixXd* H_x, VectorXd* r);

/// If rows > cols, replaces (H, r) by the compressed (cols x cols) system.
void CompressMeasurements(MatrixXd* H, VectorXd* r);

/// Mahalanobis distance r^T (H P H^T + I)^-1 r of a whitened system.
double WhitenedMahalanobis(const State& state, const std::vector<const StateVariable*>& vars,
                           const MatrixXd& H, const VectorXd& r);

/// Collects the per-feature systems (H on their own vars) into one stacked
/// system over the union of their variables.
struct StackedSystem {
  std::vector<const StateVariable*> vars;
  MatrixXd H;
  VectorXd r;
};
StackedSystem StackSystems(const std::vector<FeatureSystem>& systems);

/// Triangulation views of a track's observations at clone stamps (current
/// clone estimates, whitening diag(1/sigma_eff) with sigma_eff^2 = sigma^2 +
/// drift_sigma^2 (n - 1) / 2, the mean variance of the track noise model)
/// followed by the fixed-pose views.
std::vector<TriangulationView> TriangulationViewsOf(const State& state, const FeatureTrack& track,
                                                    const std::vector<FixedPoseObservation>& fixed,
                                                    const Vec2& sigma,
                                                    const Vec2& drift_sigma = Vec2::Zero());

/// (type, id) of variables, to re-resolve pointers after the registry changed.
using VarKey = std::pair<VarType, int64_t>;
std::vector<VarKey> KeysOf(const std::vector<const StateVariable*>& vars);
/// Resolves keys; false if one is missing.
bool ResolveKeys(const State& state, const std::vector<VarKey>& keys,
                 std::vector<const StateVariable*>* vars);

/// One EKF update with whitened systems (noise N(0, I)) kept block-sparse:
/// P H^T and H P H^T are formed from each system's own few variables
/// (O(n * sum of its columns) instead of O(n * union of columns)); the
/// result equals State::EkfUpdateIsotropic on StackSystems(systems).
Status EkfUpdateSparse(State* state, const std::vector<FeatureSystem>& systems);

/// The camera pose T_world_cam of a clone (current estimate) with the
/// state's extrinsics.
SE3d CloneCameraPose(const State& state, const Clone& clone);

/// Square-root information (whitening) of a 2x2 covariance: W with
/// W^T W = cov^-1 (W = L^-1 for cov = L L^T). False if not positive definite.
bool WhiteningOf(const Mat2& cov, Mat2* W);

}  // namespace nerfvins::estimator
