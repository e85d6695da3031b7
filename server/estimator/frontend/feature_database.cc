#include "server/estimator/frontend/feature_database.h"

#include <algorithm>
#include <iterator>

namespace nerfvins {
namespace {

using Observations = std::vector<FeatureObservation>;

/// First observation with t_ns >= t (observations are sorted by t_ns).
Observations::const_iterator LowerBound(const Observations& obs, int64_t t_ns) {
  return std::lower_bound(obs.begin(), obs.end(), t_ns,
                          [](const FeatureObservation& o, int64_t t) { return o.t_ns < t; });
}

bool HasObservationAt(const Observations& obs, int64_t t_ns) {
  const auto it = LowerBound(obs, t_ns);
  return it != obs.end() && it->t_ns == t_ns;
}

void SortById(std::vector<FeatureTrack>* tracks) {
  std::sort(tracks->begin(), tracks->end(),
            [](const FeatureTrack& a, const FeatureTrack& b) { return a.id < b.id; });
}

}  // namespace

void FeatureDatabase::AddLocked(FeatureId id, const FeatureObservation& obs) {
  auto [it, inserted] = tracks_.try_emplace(id);
  FeatureTrack& track = it->second;
  if (inserted) {
    track.id = id;
    track.observations.reserve(16);
  } else if (!track.observations.empty() && obs.t_ns <= track.observations.back().t_ns) {
    return;  // not newer than the last observation: ignored
  }
  track.observations.push_back(obs);
}

void FeatureDatabase::AddObservation(FeatureId id, const FeatureObservation& obs) {
  std::lock_guard<std::mutex> lock(mu_);
  AddLocked(id, obs);
}

void FeatureDatabase::AddObservations(
    const std::vector<std::pair<FeatureId, FeatureObservation>>& batch) {
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& [id, obs] : batch) AddLocked(id, obs);
}

std::optional<FeatureTrack> FeatureDatabase::Get(FeatureId id) const {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = tracks_.find(id);
  if (it == tracks_.end()) return std::nullopt;
  return it->second;
}

bool FeatureDatabase::Contains(FeatureId id) const {
  std::lock_guard<std::mutex> lock(mu_);
  return tracks_.count(id) > 0;
}

std::vector<FeatureTrack> FeatureDatabase::TakeLostTracks(int64_t t_ns, bool remove) {
  std::vector<FeatureTrack> out;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    const Observations& obs = it->second.observations;
    const bool lost = obs.empty() || obs.back().t_ns < t_ns;
    if (!lost) {
      ++it;
      continue;
    }
    if (remove) {
      out.push_back(std::move(it->second));
      it = tracks_.erase(it);
    } else {
      out.push_back(it->second);
      ++it;
    }
  }
  SortById(&out);
  return out;
}

std::vector<FeatureTrack> FeatureDatabase::TracksObservedAt(int64_t t_ns, bool remove) {
  std::vector<FeatureTrack> out;
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    if (!HasObservationAt(it->second.observations, t_ns)) {
      ++it;
      continue;
    }
    if (remove) {
      out.push_back(std::move(it->second));
      it = tracks_.erase(it);
    } else {
      out.push_back(it->second);
      ++it;
    }
  }
  SortById(&out);
  return out;
}

std::vector<FeatureTrack> FeatureDatabase::TracksSeenAtWithLength(int64_t t_ns,
                                                                  int min_observations) const {
  std::vector<FeatureTrack> out;
  std::lock_guard<std::mutex> lock(mu_);
  for (const auto& [id, track] : tracks_) {
    if (static_cast<int64_t>(track.observations.size()) < min_observations) continue;
    if (HasObservationAt(track.observations, t_ns)) out.push_back(track);
  }
  SortById(&out);
  return out;
}

void FeatureDatabase::RemoveObservationsBefore(int64_t t_ns) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    Observations& obs = it->second.observations;
    obs.erase(obs.begin(), obs.begin() + std::distance(obs.cbegin(), LowerBound(obs, t_ns)));
    if (obs.empty()) {
      it = tracks_.erase(it);
    } else {
      ++it;
    }
  }
}

void FeatureDatabase::RemoveObservationsAt(int64_t t_ns) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = tracks_.begin(); it != tracks_.end();) {
    Observations& obs = it->second.observations;
    const auto pos = LowerBound(obs, t_ns);
    if (pos != obs.end() && pos->t_ns == t_ns) obs.erase(pos);
    if (obs.empty()) {
      it = tracks_.erase(it);
    } else {
      ++it;
    }
  }
}

void FeatureDatabase::Erase(FeatureId id) {
  std::lock_guard<std::mutex> lock(mu_);
  tracks_.erase(id);
}

void FeatureDatabase::Clear() {
  std::lock_guard<std::mutex> lock(mu_);
  tracks_.clear();
}

size_t FeatureDatabase::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return tracks_.size();
}

}  // namespace nerfvins
