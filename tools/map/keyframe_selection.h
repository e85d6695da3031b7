// Keyframe poses and keyframe selection for `nerfvins-map build`.
//
// Poses of camera frames: the IMU trajectory (ground truth or a TUM file, e.g.
// a VIO run's output) is interpolated at t_imu = t_cam + time_offset (Kalibr
// timeshift_cam_imu) and composed with the extrinsics:
//     T_world_cam(t_cam) = T_world_imu(t_cam + time_offset) * T_imu_cam.
// Interpolation is geodesic between the two bracketing poses (slerp of the
// rotation, linear translation, lie.h Interpolate); frames outside the
// trajectory or in a gap longer than max_gap get no pose.
//
// Selection: a frame becomes a keyframe when it moved far enough from the
// last keyframe,
//     |p_i - p_last| >= k * translation   or   angle(R_last^T R_i) >= k * rotation,
// scanning the run in time order (the first frame with a pose is always a
// keyframe). `translation` and `rotation` set the trade-off (defaults 0.10 m
// and 10 deg, or the user's minimum thresholds); the factor k is chosen by
// bisection so that the count comes out as close to the target as possible
// without exceeding it. With user minimums, k >= 1 (keyframes are never
// closer than them, even if that gives fewer than the target); without, k >= 0
// (k = 0 keeps every frame, used when the run has no more frames than the
// target). Because the rule is "moved since the last keyframe", keyframes
// spread over the whole run wherever the camera moves.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::map {

struct StampedSe3 {
  int64_t t_ns = 0;
  SE3d T;
};

/// Sorts by time and drops repeated stamps (keeps the first).
std::vector<StampedSe3> SortedUnique(std::vector<StampedSe3> trajectory);

/// The pose at t_ns from a time-sorted trajectory, or nullopt if t_ns lies
/// outside it or between two poses more than max_gap_ns apart.
std::optional<SE3d> InterpolatePose(const std::vector<StampedSe3>& trajectory, int64_t t_ns,
                                    int64_t max_gap_ns);

struct KeyframeSelectionOptions {
  /// Keyframes wanted, >= 1.
  int target_count = 300;
  /// User minimum thresholds (<= 0 = not given).
  double min_translation_m = 0.0;
  double min_rotation_deg = 0.0;

  Status Validate() const;
};

struct KeyframeSelection {
  std::vector<int> indices;    ///< into the pose list, increasing
  double translation_m = 0.0;  ///< the thresholds used (k * translation)
  double rotation_deg = 0.0;
};

/// Greedy selection with fixed thresholds (see the file comment).
std::vector<int> SelectWithThresholds(const std::vector<SE3d>& T_world_cam, double translation_m,
                                      double rotation_deg);

/// Selection adapted to the target count (see the file comment).
KeyframeSelection SelectKeyframes(const std::vector<SE3d>& T_world_cam,
                                  const KeyframeSelectionOptions& options);

}  // namespace nerfvins::map
