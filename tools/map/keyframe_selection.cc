#include "tools/map/keyframe_selection.h"

#include <algorithm>
#include <cmath>

namespace nerfvins::map {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kDefaultTranslationM = 0.10;
constexpr double kDefaultRotationDeg = 10.0;
}  // namespace

std::vector<StampedSe3> SortedUnique(std::vector<StampedSe3> t) {
  std::stable_sort(t.begin(), t.end(),
                   [](const StampedSe3& a, const StampedSe3& b) { return a.t_ns < b.t_ns; });
  t.erase(std::unique(t.begin(), t.end(),
                      [](const StampedSe3& a, const StampedSe3& b) { return a.t_ns == b.t_ns; }),
          t.end());
  return t;
}

std::optional<SE3d> InterpolatePose(const std::vector<StampedSe3>& traj, int64_t t_ns,
                                    int64_t max_gap_ns) {
  if (traj.empty() || t_ns < traj.front().t_ns || t_ns > traj.back().t_ns) return std::nullopt;
  auto hi = std::lower_bound(traj.begin(), traj.end(), t_ns,
                             [](const StampedSe3& s, int64_t t) { return s.t_ns < t; });
  if (hi->t_ns == t_ns) return hi->T;
  auto lo = hi - 1;
  if (hi->t_ns - lo->t_ns > max_gap_ns) return std::nullopt;
  const double alpha =
      static_cast<double>(t_ns - lo->t_ns) / static_cast<double>(hi->t_ns - lo->t_ns);
  return Interpolate(lo->T, hi->T, alpha);
}

Status KeyframeSelectionOptions::Validate() const {
  if (target_count < 1)
    return InvalidArgumentError("target_count must be >= 1, got " + std::to_string(target_count));
  if (!std::isfinite(min_translation_m) || !std::isfinite(min_rotation_deg))
    return InvalidArgumentError("min_translation_m and min_rotation_deg must be finite");
  return Status::Ok();
}

std::vector<int> SelectWithThresholds(const std::vector<SE3d>& poses, double translation_m,
                                      double rotation_deg) {
  std::vector<int> out;
  if (poses.empty()) return out;
  out.push_back(0);
  const double rot = rotation_deg * kDeg;
  for (size_t i = 1; i < poses.size(); ++i) {
    const SE3d& last = poses[out.back()];
    const double d = (poses[i].p() - last.p()).norm();
    const double a = last.q().angularDistance(poses[i].q());
    if (d >= translation_m || a >= rot) out.push_back(static_cast<int>(i));
  }
  return out;
}

KeyframeSelection SelectKeyframes(const std::vector<SE3d>& poses,
                                  const KeyframeSelectionOptions& o) {
  const bool user_min = o.min_translation_m > 0.0 || o.min_rotation_deg > 0.0;
  // The trade-off between metres and degrees; a threshold the user did not
  // give stays at its default (scaled by k like the other).
  const double t_ref = o.min_translation_m > 0.0 ? o.min_translation_m : kDefaultTranslationM;
  const double r_ref = o.min_rotation_deg > 0.0 ? o.min_rotation_deg : kDefaultRotationDeg;
  const int target = std::max(1, o.target_count);
  auto run = [&](double k) {
    KeyframeSelection s;
    s.indices = SelectWithThresholds(poses, k * t_ref, k * r_ref);
    s.translation_m = k * t_ref;
    s.rotation_deg = k * r_ref;
    return s;
  };
  const double k_lo = user_min ? 1.0 : 0.0;
  KeyframeSelection lo = run(k_lo);
  if (static_cast<int>(lo.indices.size()) <= target) return lo;
  // Grow k until the count drops to the target or below.
  double k_hi = std::max(1.0, k_lo) * 2.0;
  KeyframeSelection hi = run(k_hi);
  for (int i = 0; i < 60 && static_cast<int>(hi.indices.size()) > target; ++i) {
    k_hi *= 2.0;
    hi = run(k_hi);
  }
  // Bisection on k: `best` is the largest count <= target seen (the count is
  // not strictly monotone in k, so keep the best rather than the last).
  KeyframeSelection best = hi;
  double a = k_lo, b = k_hi;
  for (int i = 0; i < 60 && static_cast<int>(best.indices.size()) != target; ++i) {
    const double m = 0.5 * (a + b);
    KeyframeSelection s = run(m);
    const int n = static_cast<int>(s.indices.size());
    if (n > target) {
      a = m;
    } else {
      b = m;
      if (n > static_cast<int>(best.indices.size())) best = std::move(s);
    }
    if (b - a < 1e-9 * b) break;
  }
  return best;
}

}  // namespace nerfvins::map
