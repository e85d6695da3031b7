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
  int rows = 0;        ///< stacked rows after nullspace projection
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
  /// is not usable.
  bool ProcessTrack(const State& state, const FeatureTrack& track,
                    const std::vector<FixedPoseObservation>& fixed, FeatureSystem* system,
                    Vec3* p_world, MsckfStats* stats);

  /// The triangulation views of a track (clone stamps only) and fixed views.
  std::vector<TriangulationView> ViewsOf(const State& state, const FeatureTrack& track,
                                         const std::vector<FixedPoseObservation>& fixed) const;

  /// chi^2 threshold for `dof` rows.
  double Chi2Threshold(int dof) { return options_.chi2_multiplier * chi2_.Quantile(dof); }
  const MsckfOptions& options() const { return options_; }
  const LinearizationOptions& linearization() const { return lin_; }

 private:
  MsckfOptions options_;
  LinearizationOptions lin_;
  Chi2Table chi2_;
};

}  // namespace nerfvins::estimator
