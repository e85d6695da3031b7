// The MSCKF update (Mourikis & Roumeliotis 2007, sec. III-C/D): every feature
// track that ends (lost, or reaching the oldest clone before it is
// marginalized) is used once:
//
//   1. triangulate the point from its clone observations (+ fixed-pose views);
//   2. stack its whitened residuals and Jacobians (feature_update.h);
//   3. project onto the left nullspace of H_f, removing the point;
//   4. chi^2 gate: r_o^T (H_o P H_o^T + I)^-1 r_o <= chi2_multiplier *
//      chi2_{0.95}(dim r_o); rejected tracks are outliers and dropped;
//   5. stack the accepted systems over the union of their clones, compress by
//      QR when rows > columns, and apply one EKF update (State::EkfUpdate).
//
// A track needs min_track_length clone observations, or at least one clone
// observation together with at least one fixed-pose view (the map update).
#pragma once

#include <string>
#include <unordered_map>
#include <vector>

#include "server/estimator/chi2.h"
#include "server/estimator/feature_update.h"
#include "server/estimator/frontend/feature_database.h"
#include "server/estimator/state.h"
#include "server/estimator/triangulation.h"

namespace nerfvins::estimator {

struct MsckfOptions {
  /// Pixel noise of a tracked feature, px (1 sigma, each axis). (0, 1000].
  double pixel_sigma = 1.0;
  /// Random-walk drift of a track per image, px (1 sigma, each axis; see
  /// LinearizationOptions in feature_update.h). [0, 1000]; 0 = white noise only.
  double pixel_drift_sigma = 0.0;
  /// The chi^2 gate is chi2_multiplier * chi2_{0.95}(dof). (0, 1e6].
  double chi2_multiplier = 1.0;
  /// Fewest clone observations of a track used without fixed-pose views. >= 2.
  int min_track_length = 3;
  /// The per-view gate of ProcessTrack (a bad fixed-pose view is left out of
  /// a track instead of rejecting the track). false: a track and its views
  /// pass or fail the chi^2 test together (the behaviour before issue 13).
  bool per_view_gate = true;
  TriangulationOptions triangulation;

  /// Errors name "<prefix>.<field>" (prefix "msckf" in the YAML).
  Status Validate(const std::string& prefix = "msckf") const;
};

/// What one update did.
struct MsckfStats {
  int candidates = 0;            ///< tracks offered
  int used = 0;                  ///< tracks that entered the update
  int too_short = 0;             ///< too few clone observations
  int triangulation_failed = 0;  ///< see last_triangulation_failure
  int chi2_rejected = 0;
  int fixed_rows = 0;  ///< rows from fixed-pose views (before projection)
  /// Fixed-pose views left out of a track by the per-view gate (see
  /// ProcessTrack); the track was used with the others.
  int fixed_views_rejected = 0;
  int rows = 0;  ///< stacked rows after nullspace projection
  std::string last_triangulation_failure;
};

using FixedObservationMap = std::unordered_map<FeatureId, std::vector<FixedPoseObservation>>;

class MsckfUpdater {
 public:
  MsckfUpdater(const MsckfOptions& options, const LinearizationOptions& lin)
      : options_(options), lin_(lin), chi2_(0.95) {}

  /// Uses each track (observations at clone stamps) with its fixed-pose
  /// observations from `fixed` (may be null). The state is unchanged if no
  /// track passes. Errors only for internal numerical failures.
  Status Update(State* state, const std::vector<FeatureTrack>& tracks,
                const FixedObservationMap* fixed, MsckfStats* stats);

  /// Steps 1-4 for one track; false (with the reason counted in stats) if it
  /// is not usable. `lin` (default: the updater's) sets the noise of the
  /// clone observations (the map update's live keypoints differ from KLT).
  ///
  /// Per-view gate: when a track with fixed-pose views fails the chi^2 test,
  /// one bad view (a render with a wrong match) must not reject the track.
  /// The views are then left out one at a time, greedily, the one whose
  /// removal gives the smallest d^2 / threshold first, until the rest passes;
  /// a track whose views all go is used alone if it is long enough
  /// (min_track_length). Each view left out counts in fixed_views_rejected.
  bool ProcessTrack(const State& state, const FeatureTrack& track,
                    const std::vector<FixedPoseObservation>& fixed, FeatureSystem* system,
                    Vec3* p_world, MsckfStats* stats, const LinearizationOptions* lin = nullptr);

  /// The triangulation views of a track (clone stamps only) and fixed views.
  std::vector<TriangulationView> ViewsOf(const State& state, const FeatureTrack& track,
                                         const std::vector<FixedPoseObservation>& fixed) const;

  /// chi^2 threshold for `dof` rows.
  double Chi2Threshold(int dof) { return options_.chi2_multiplier * chi2_.Quantile(dof); }
  const MsckfOptions& options() const { return options_; }
  const LinearizationOptions& linearization() const { return lin_; }

 private:
  /// Outcome of one try of a track with a given set of views.
  enum class Try { kUsed, kUnusable, kChi2 };
  Try TryTrack(const State& state, const FeatureTrack& track,
               const std::vector<FixedPoseObservation>& fixed, const LinearizationOptions& lin,
               FeatureSystem* system, Vec3* p_world, double* d2_over_threshold, MsckfStats* stats);

  MsckfOptions options_;
  LinearizationOptions lin_;
  Chi2Table chi2_;
};

}  // namespace nerfvins::estimator
