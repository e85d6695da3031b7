#include "server/estimator/msckf_update.h"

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

bool MsckfUpdater::ProcessTrack(const State& state, const FeatureTrack& track,
                                const std::vector<FixedPoseObservation>& fixed,
                                FeatureSystem* system, Vec3* p_world, MsckfStats* stats) {
  int n_clone = 0;
  for (const FeatureObservation& o : track.observations)
    if (state.clones.count(o.t_ns)) ++n_clone;
  const bool enough = n_clone >= options_.min_track_length ||
                      (n_clone >= 1 && !fixed.empty() && n_clone + fixed.size() >= 2);
  if (!enough) {
    ++stats->too_short;
    return false;
  }
  const std::vector<TriangulationView> views = ViewsOf(state, track, fixed);
  const TriangulationResult tri = Triangulate(views, options_.triangulation);
  if (!tri.ok()) {
    ++stats->triangulation_failed;
    stats->last_triangulation_failure = tri.message;
    return false;
  }
  if (!BuildPointSystem(state, track.observations, fixed, tri.p_world, lin_, system).ok()) {
    ++stats->triangulation_failed;
    stats->last_triangulation_failure = "point behind a camera at the linearization point";
    return false;
  }
  const int fixed_rows = system->num_fixed_rows;
  NullspaceProject(&system->H_f, &system->H_x, &system->r);
  if (fixed_rows == 0) EnforceGaugeNullspace(state, system->vars, lin_, &system->H_x);
  if (system->r.size() == 0) {
    ++stats->too_short;
    return false;
  }
  const double d2 = WhitenedMahalanobis(state, system->vars, system->H_x, system->r);
  if (!(d2 <= Chi2Threshold(static_cast<int>(system->r.size())))) {
    ++stats->chi2_rejected;
    return false;
  }
  stats->fixed_rows += fixed_rows;
  *p_world = tri.p_world;
  return true;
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
