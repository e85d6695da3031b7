// SLAM features: long tracks kept in the state as anchored inverse-depth
// points (state.h, measurement.h), updated with every new observation.
//
// Delayed initialization (Li & Mourikis 2012, "Optimization-based estimator
// design for vision-aided inertial navigation", sec. III; also Geneva et al.
// 2020, sec. V-C): a track that reached the window length is triangulated,
// anchored at its newest clone, and its whitened system
//     r = H_x dx + H_f df + n,   n ~ N(0, I)
// is rotated by the QR decomposition of H_f = [Q1 Q2] [R1; 0]:
//     Q1^T r = H_x1 dx + R1 df + n1      (3 rows: they define the feature)
//     Q2^T r = H_x2 dx + n2              (the MSCKF part)
// If the nullspace part passes the chi^2 gate, the feature joins the state
// with   df = R1^-1 (Q1^T r - H_x1 dx - n1):
//     f^ += R1^-1 Q1^T r,   P_f,all = -R1^-1 H_x1 P_x,all,
//     P_ff = R1^-1 (H_x1 P_xx H_x1^T + I) R1^-T
// (State::AddVariable with J = -R1^-1 H_x1 and Q = R1^-1 R1^-T), and the
// nullspace part then updates the state as an MSCKF measurement.
//
// Update: each observation z of feature f in the newest clone k gives
// r = W (z - pi(p_cam_k(p_world(f, anchor)))), with Jacobians on f, the
// anchor clone, clone k and (when calibrated) the extrinsics; systems are
// chi^2-gated one by one and applied in one EKF update.
//
// Re-anchoring: before the anchor clone A is marginalized, every feature
// anchored there is moved to the newest clone B,
//     f' = g(f, A, B) = invdepth(T_cam_B^-1 T_world_A_cam (p_anchorcam(f))),
// and its covariance rows become J P with J = dg/d(f, A, B, extrinsics)
// (State::TransformVariable). A feature that would be behind B is dropped.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "server/estimator/chi2.h"
#include "server/estimator/feature_update.h"
#include "server/estimator/msckf_update.h"
#include "server/estimator/state.h"

namespace nerfvins::estimator {

/// Upper bound of SlamOptions::max_features (3 state entries each).
constexpr int kMaxSlamFeatures = 300;

struct SlamOptions {
  /// Most SLAM features in the state at once. [0, kMaxSlamFeatures] (0
  /// disables SLAM).
  int max_features = 50;
  /// Pixel noise of SLAM observations, px. (0, 1000].
  double pixel_sigma = 1.0;
  /// chi^2 gate multiplier for SLAM updates and initialization. (0, 1e6].
  double chi2_multiplier = 1.0;
  /// Random-walk drift of a tracked feature per image, px (1 sigma, each
  /// axis; the frame-to-frame KLT error model of feature_update.h). A SLAM
  /// feature lives for many images, so its track's drift is not a white
  /// error: it is modelled as process noise on the feature's anchored
  /// bearing, (alpha, beta) += N(0, (drift / f)^2) per image (AddDriftNoise).
  /// >= 0; 0 = a fixed point with white pixel noise only.
  double pixel_drift_sigma = 0.0;
  /// Prior-free inverse depth must stay in [1/max_depth, 1/min_depth] of the
  /// triangulation options; a feature whose depth leaves it is removed.
  Status Validate(const std::string& prefix = "slam") const;
};

struct SlamStats {
  int updated = 0;   ///< features used in this frame's update
  int rejected = 0;  ///< observations rejected by the chi^2 gate
  int initialized = 0;
  int init_rejected = 0;  ///< candidates that failed triangulation or the gate
  int removed = 0;        ///< lost or invalid features marginalized
  int reanchored = 0;
  int fixed_used = 0;  ///< fixed-pose observations applied to SLAM features
};

class SlamFeatures {
 public:
  SlamFeatures(const SlamOptions& options, const LinearizationOptions& lin,
               const TriangulationOptions& tri)
      : options_(options), lin_(lin), tri_(tri), chi2_(0.95) {}

  const SlamOptions& options() const { return options_; }

  /// Delayed initialization of candidate tracks (in order, while below the
  /// cap). `fixed` adds fixed-pose views (may be null). Returns the ids that
  /// joined the state in `initialized` (their tracks must not be reused).
  Status Initialize(State* state, const std::vector<FeatureTrack>& candidates,
                    const FixedObservationMap* fixed, std::vector<FeatureId>* initialized,
                    SlamStats* stats);

  /// Updates the SLAM features observed at clone `t_ns` (z by feature id).
  /// Observations of ids that are not SLAM features are ignored.
  Status Update(State* state, int64_t t_ns, const std::vector<std::pair<FeatureId, Vec2>>& obs,
                SlamStats* stats);

  /// Applies fixed-pose observations to SLAM features (by id).
  Status UpdateFixed(State* state,
                     const std::vector<std::pair<FeatureId, FixedPoseObservation>>& obs,
                     SlamStats* stats);

  /// Process noise of the track drift (SlamOptions::pixel_drift_sigma) on
  /// every SLAM feature for one image interval; `focal` = (fx, fy) px.
  void AddDriftNoise(State* state, const Vec2& focal) const;

  /// Marginalizes the SLAM features whose last observation is older than t_ns.
  Status RemoveLost(State* state, int64_t t_ns, SlamStats* stats);
  /// Marginalizes one feature / several (one reallocation).
  Status Remove(State* state, FeatureId id);
  Status RemoveMany(State* state, const std::vector<FeatureId>& ids);

  /// Moves the features anchored at clone `t_old` to clone `t_new`.
  Status Reanchor(State* state, int64_t t_old, int64_t t_new, SlamStats* stats);

  /// Current world position of a SLAM feature.
  static Vec3 WorldPoint(const State& state, const SlamFeature& f, bool fej);

  /// Whitened 2-row system of one observation z of feature `f` by clone
  /// t_ns: H_x over (clone, anchor if different, extrinsics, the feature if
  /// it is in the state) and H_f = d r / d f. False if a clone is missing or
  /// the point is behind the camera.
  bool BuildObservation(const State& state, const SlamFeature& f, int64_t t_ns, const Vec2& z,
                        FeatureSystem* sys) const;
  /// The same for a fixed-pose view (H_x over the anchor, extrinsics, feature).
  bool BuildFixedObservation(const State& state, const SlamFeature& f,
                             const FixedPoseObservation& o, FeatureSystem* sys) const;

 private:
  // Applies chi^2-gated systems in one update.
  Status ApplySystems(State* state, std::vector<FeatureSystem>* systems, int* used, int* rejected);

  SlamOptions options_;
  LinearizationOptions lin_;
  TriangulationOptions tri_;
  Chi2Table chi2_;
};

}  // namespace nerfvins::estimator
