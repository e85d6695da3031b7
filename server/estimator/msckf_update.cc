#include "server/estimator/msckf_update.h"

#include <cmath>
#include <limits>
#include <sstream>

namespace nerfvins::estimator {

Status MsckfOptions::Validate(const std::string& prefix) const {
  auto err = [&](const std::string& field, const std::string& rule, double v) {
    std::ostringstream os;
    os << prefix << "." << field << " must be " << rule << ", got " << v;
    return InvalidArgumentError(os.str());
  };
  // Upper bounds: session overrides come from clients (issue 17).
  if (!(pixel_sigma > 0 && pixel_sigma <= 1000))
    return err("pixel_sigma", "in (0, 1000]", pixel_sigma);
  if (!(pixel_drift_sigma >= 0 && pixel_drift_sigma <= 1000))
    return err("pixel_drift_sigma", "in [0, 1000]", pixel_drift_sigma);
  if (!(chi2_multiplier > 0 && chi2_multiplier <= 1e6))
    return err("chi2_multiplier", "in (0, 1e6]", chi2_multiplier);
  if (min_track_length < 2 || min_track_length > 60)
    return err("min_track_length", "in [2, 60]", min_track_length);
  return triangulation.Validate(prefix + ".triangulation");
}

std::vector<TriangulationView> MsckfUpdater::ViewsOf(
    const State& state, const FeatureTrack& track,
    const std::vector<FixedPoseObservation>& fixed) const {
  return TriangulationViewsOf(state, track, fixed, lin_.sigma, lin_.drift_sigma);
}

MsckfUpdater::Try MsckfUpdater::TryTrack(const State& state, const FeatureTrack& track,
                                         const std::vector<FixedPoseObservation>& fixed,
                                         const LinearizationOptions& lin, FeatureSystem* system,
                                         Vec3* p_world, double* d2_over_threshold,
                                         MsckfStats* stats) {
  int n_clone = 0;
  for (const FeatureObservation& o : track.observations)
    if (state.clones.count(o.t_ns)) ++n_clone;
  const bool enough = n_clone >= options_.min_track_length ||
                      (n_clone >= 1 && !fixed.empty() && n_clone + fixed.size() >= 2);
  if (!enough) {
    ++stats->too_short;
    return Try::kUnusable;
  }
  // Weighted with `lin`, the same noise the system below is whitened with.
  const std::vector<TriangulationView> views =
      TriangulationViewsOf(state, track, fixed, lin.sigma, lin.drift_sigma);
  const TriangulationResult tri = Triangulate(views, options_.triangulation);
  if (!tri.ok()) {
    ++stats->triangulation_failed;
    stats->last_triangulation_failure = tri.message;
    return Try::kUnusable;
  }
  *system = FeatureSystem();
  if (!BuildPointSystem(state, track.observations, fixed, tri.p_world, lin, system).ok()) {
    ++stats->triangulation_failed;
    stats->last_triangulation_failure = "point behind a camera at the linearization point";
    return Try::kUnusable;
  }
  const int fixed_rows = system->num_fixed_rows;
  NullspaceProject(&system->H_f, &system->H_x, &system->r);
  if (fixed_rows == 0) EnforceGaugeNullspace(state, system->vars, lin, &system->H_x);
  if (system->r.size() == 0) {
    ++stats->too_short;
    return Try::kUnusable;
  }
  const double d2 = WhitenedMahalanobis(state, system->vars, system->H_x, system->r);
  const double threshold = Chi2Threshold(static_cast<int>(system->r.size()));
  *d2_over_threshold = std::isfinite(d2) ? d2 / threshold : std::numeric_limits<double>::infinity();
  if (!(d2 <= threshold)) return Try::kChi2;
  stats->fixed_rows += fixed_rows;
  *p_world = tri.p_world;
  return Try::kUsed;
}

bool MsckfUpdater::ProcessTrack(const State& state, const FeatureTrack& track,
                                const std::vector<FixedPoseObservation>& fixed,
                                FeatureSystem* system, Vec3* p_world, MsckfStats* stats,
                                const LinearizationOptions* lin_override) {
  const LinearizationOptions& lin = lin_override ? *lin_override : lin_;
  double ratio = 0;
  Try t = TryTrack(state, track, fixed, lin, system, p_world, &ratio, stats);
  if (t == Try::kUsed) return true;
  if (t == Try::kUnusable || fixed.empty() || !options_.per_view_gate) {
    if (t == Try::kChi2) ++stats->chi2_rejected;
    return false;
  }
  // The per-view gate (see the header). Only the try that is kept counts in
  // the track's stats.
  std::vector<FixedPoseObservation> kept = fixed;
  int left_out = 0;
  while (!kept.empty()) {
    int best = -1;
    double best_ratio = std::numeric_limits<double>::infinity();
    FeatureSystem best_system;
    Vec3 best_p = Vec3::Zero();
    MsckfStats best_stats;
    for (size_t j = 0; j < kept.size(); ++j) {
      std::vector<FixedPoseObservation> without = kept;
      without.erase(without.begin() + static_cast<std::ptrdiff_t>(j));
      FeatureSystem sys;
      Vec3 p;
      MsckfStats sj;
      double r = std::numeric_limits<double>::infinity();
      if (TryTrack(state, track, without, lin, &sys, &p, &r, &sj) == Try::kUnusable) continue;
      if (r < best_ratio) {
        best_ratio = r;
        best = static_cast<int>(j);
        best_system = std::move(sys);
        best_p = p;
        best_stats = sj;
      }
    }
    if (best < 0) break;  // every removal leaves an unusable track
    kept.erase(kept.begin() + best);
    ++left_out;
    if (best_ratio <= 1.0) {  // that try passed: it is the track's system
      *system = std::move(best_system);
      *p_world = best_p;
      stats->fixed_rows += best_stats.fixed_rows;
      stats->fixed_views_rejected += left_out;
      return true;
    }
  }
  ++stats->chi2_rejected;
  return false;
}

Status MsckfUpdater::Update(State* state, const std::vector<FeatureTrack>& tracks,
                            const FixedObservationMap* fixed, MsckfStats* stats) {
  static const std::vector<FixedPoseObservation> kNone;
  std::vector<FeatureSystem> systems;
  systems.reserve(tracks.size());
  for (const FeatureTrack& t : tracks) {
    ++stats->candidates;
    const std::vector<FixedPoseObservation>* f = &kNone;
    if (fixed) {
      auto it = fixed->find(t.id);
      if (it != fixed->end()) f = &it->second;
    }
    FeatureSystem sys;
    Vec3 p;
    if (!ProcessTrack(*state, t, *f, &sys, &p, stats)) continue;
    ++stats->used;
    systems.push_back(std::move(sys));
  }
  if (systems.empty()) return Status::Ok();
  StackedSystem s = StackSystems(systems);
  stats->rows += static_cast<int>(s.r.size());
  CompressMeasurements(&s.H, &s.r);
  return state->EkfUpdateIsotropic(s.vars, s.H, s.r, 1.0);
}

}  // namespace nerfvins::estimator
