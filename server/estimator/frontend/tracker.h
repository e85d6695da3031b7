// The visual front end's interface to the filter: a tracker consumes images
// and appends observations to a FeatureDatabase.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <utility>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/estimator/frontend/feature_database.h"

namespace nerfvins {

/// Per-image report of the front end.
struct TrackerStats {
  int num_tracked = 0;          ///< features carried over from the previous image
  int num_new = 0;              ///< newly detected features
  int num_rejected_klt = 0;     ///< lost by KLT (status / forward-backward / border)
  int num_rejected_ransac = 0;  ///< rejected by the fundamental-matrix RANSAC
  int num_active = 0;           ///< features observed in this image
  double ms = 0.0;              ///< wall time of Track()
};

/// A feature currently tracked in the latest image.
struct ActiveFeature {
  FeatureId id = 0;
  Vec2 uv = Vec2::Zero();  ///< distorted pixel in the latest image
};

class Tracker {
 public:
  virtual ~Tracker() = default;
  /// Tracks into a new image (CV_8UC1, or CV_8UC3 in R,G,B order) stamped
  /// t_ns (strictly increasing). Appends the observations to the database.
  /// Implementations check the image (empty, type, size against their
  /// camera) and return INVALID_ARGUMENT naming both sizes, changing
  /// nothing: the estimator relies on this check (it makes none of its own).
  virtual Result<TrackerStats> Track(int64_t t_ns, const cv::Mat& image) = 0;
  /// The features observed in the latest image.
  virtual std::vector<ActiveFeature> ActiveFeatures() const = 0;
  /// Starts a new track at a pixel of the latest image (e.g. seeded by a map
  /// match); it is tracked from the next image on. Returns its id.
  virtual Result<FeatureId> AddFeature(const Vec2& uv) = 0;
  /// The database observations are appended to.
  virtual std::shared_ptr<FeatureDatabase> database() const = 0;
  /// Optional motion hint for the next Track() call: the rotation of the
  /// camera from the latest image to the next one (p_cam_next = R_curr_prev
  /// p_cam_latest), e.g. integrated from the gyro. Trackers that do not
  /// predict (descriptor matching) ignore it; that is the default.
  virtual void SetPredictedRotation(const Mat3& /*R_curr_prev*/) {}
};

}  // namespace nerfvins
