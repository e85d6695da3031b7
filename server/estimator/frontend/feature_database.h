// Feature tracks shared between the front end (which appends observations)
// and the filter (which consumes and prunes them).
//
// A track is the list of observations of one 3D point, one per image, in time
// order. `uv` is the measured (distorted) pixel; `xy` the undistorted
// normalized image coordinate (x/z, y/z in the camera frame), which is what
// the filter's measurement model uses.
#pragma once

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <utility>
#include <vector>

#include "nerfvins/sdk/lie.h"

namespace nerfvins {

using FeatureId = uint64_t;

struct FeatureObservation {
  int64_t t_ns = 0;        ///< camera timestamp of the image
  Vec2 uv = Vec2::Zero();  ///< distorted pixel
  Vec2 xy = Vec2::Zero();  ///< undistorted normalized coordinate
};

struct FeatureTrack {
  FeatureId id = 0;
  std::vector<FeatureObservation> observations;  ///< strictly increasing t_ns
};

/// Thread-safe store of feature tracks, keyed by id.
///
/// Every method takes one internal lock, so each call is atomic with respect
/// to the others (a reader never sees half of a batch added by
/// AddObservations). Queries that return several tracks return copies sorted
/// by increasing id, so results are deterministic. Cost: the multi-track
/// queries scan all tracks and binary-search each track's observations
/// (O(N log L) for N tracks of length L); nothing allocates but the copies.
class FeatureDatabase {
 public:
  /// Appends an observation (creating the track if new). Observations of a
  /// track must arrive in increasing time; an older one is ignored.
  /// (Also one at an equal time: t_ns is strictly increasing per track.)
  void AddObservation(FeatureId id, const FeatureObservation& obs);

  /// Appends a batch (e.g. all observations of one image) under one lock,
  /// with the same per-observation rule as AddObservation.
  void AddObservations(const std::vector<std::pair<FeatureId, FeatureObservation>>& batch);

  /// A copy of one track, if present.
  std::optional<FeatureTrack> Get(FeatureId id) const;
  /// Whether a track is present (Get without the copy).
  bool Contains(FeatureId id) const;

  /// Tracks whose last observation is older than t_ns (they are no longer
  /// tracked: "lost"). With `remove`, they are erased from the database.
  std::vector<FeatureTrack> TakeLostTracks(int64_t t_ns, bool remove);

  /// Tracks that have an observation at exactly t_ns (e.g. the clone being
  /// marginalized). With `remove`, erased.
  std::vector<FeatureTrack> TracksObservedAt(int64_t t_ns, bool remove);

  /// Tracks observed at t_ns with at least `min_observations` (any order).
  std::vector<FeatureTrack> TracksSeenAtWithLength(int64_t t_ns, int min_observations) const;

  /// Drops every observation older than t_ns; tracks that become empty go.
  void RemoveObservationsBefore(int64_t t_ns);
  /// Drops observations at exactly t_ns (a marginalized clone).
  void RemoveObservationsAt(int64_t t_ns);
  void Erase(FeatureId id);
  /// Removes every track.
  void Clear();

  /// Number of tracks.
  size_t size() const;

 private:
  void AddLocked(FeatureId id, const FeatureObservation& obs);

  mutable std::mutex mu_;
  std::unordered_map<FeatureId, FeatureTrack> tracks_;
};

}  // namespace nerfvins
