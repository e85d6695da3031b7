// Zero-velocity update (ZUPT) while the device is still.
//
// When the device does not move between two images, the IMU samples between
// them measure only gravity and the biases, and the velocity is zero. For
// each sample i (rate r, noise densities sigma of ImuNoise, inflated by
// noise_multiplier for vibration) the residuals are
//
//   gyro:  r = w_m,i - b_g                      H_bg = I
//   accel: r = a_m,i - b_a - R^T (0, 0, g)      H_dtheta = [R^T (0,0,g)]x, H_ba = I
//          (R = R^ Exp(dtheta) gives R^T e ~= R^^T e + [R^^T e]x dtheta)
//   noise: (noise_multiplier sigma)^2 r each axis
//
// plus the velocity itself, r = -v^, H_v = I, noise velocity_sigma^2. The
// update is applied when
//   * the median pixel motion of the features tracked into this image is at
//     most max_disparity_px (when an image disparity is available), and
//   * the estimated speed is at most max_velocity_mps, and
//   * with chi2_multiplier > 0, the Mahalanobis distance passes
//     chi2_multiplier * chi2_{0.95}(rows) (0 disables this IMU-only gate,
//     useful on vibrating platforms whose still periods are noisy).
// The estimator does not clone the pose of an image used for a ZUPT (no
// motion: no parallax), so the window keeps informative clones.
#pragma once

#include <string>
#include <vector>

#include "server/estimator/chi2.h"
#include "server/estimator/propagator.h"
#include "server/estimator/state.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

struct ZuptOptions {
  /// Try a ZUPT at every image. Off by default: hand-held motion is rarely
  /// still, and the vision update does not need it; on for platforms that
  /// sit still (robots, the MAV of EuRoC before take-off).
  bool enabled = false;
  /// Only until the first image that is not still (then never again).
  bool only_at_beginning = false;
  /// Largest median feature motion between two images, px. <= 0 disables.
  double max_disparity_px = 0.5;
  /// Largest estimated speed for a ZUPT, m/s. (0, 1000].
  double max_velocity_mps = 0.2;
  /// Gate multiplier; 0 disables the chi^2 gate. [0, 1e6].
  double chi2_multiplier = 1.0;
  /// Inflation of the IMU noise in the ZUPT residuals. (0, 1e6].
  double noise_multiplier = 10.0;
  /// Noise of the zero-velocity pseudo-measurement, m/s. (0, 100].
  double velocity_sigma = 0.01;

  Status Validate(const std::string& prefix = "zupt") const;
};

class ZuptUpdater {
 public:
  ZuptUpdater(const ZuptOptions& options, const ImuNoise& noise, double gravity = kGravity)
      : options_(options), noise_(noise), gravity_(gravity), chi2_(0.95) {}

  /// Tries a ZUPT with the IMU knots between the previous and this image (the
  /// state already propagated to this image). `disparity_px` < 0 means
  /// unknown. Returns whether it was applied; `why` says why not.
  Result<bool> TryUpdate(State* state, const std::vector<ImuKnot>& knots, double disparity_px,
                         std::string* why);

  const ZuptOptions& options() const { return options_; }

 private:
  ZuptOptions options_;
  ImuNoise noise_;
  double gravity_;
  Chi2Table chi2_;
};

}  // namespace nerfvins::estimator
