// KLT front end: FAST corners on a grid, tracked with pyramidal Lucas-Kanade,
// outliers rejected by a forward-backward check and fundamental-matrix RANSAC.
//
// Per image (Track):
//   1. Grey: CV_8UC3 (R,G,B) -> grey (ITU-R 601 weights), CV_8UC1 as is. Then
//      the photometric normalization `histogram`: none | equalize (global
//      histogram equalization) | clahe (contrast-limited adaptive).
//   2. Pyramid: cv::buildOpticalFlowPyramid once per image, with the Scharr
//      derivatives, padded for the LK window. The pyramid of image k is the
//      "previous" pyramid of image k+1, so it is never rebuilt.
//   3. Tracking (Lucas & Kanade 1981; pyramidal form: Bouguet 2000): every
//      feature of the previous image is tracked into this one with
//      cv::calcOpticalFlowPyrLK. The initial guess is the previous pixel, or,
//      when SetPredictedRotation(R_curr_prev) was called, the rotation-only
//      prediction u' = pi(R_curr_prev pi^-1(u)) (exact for points at
//      infinity). A track is dropped when LK fails (status 0 or the minimum
//      eigenvalue test), when it ends within `border_px` of the image edge, or
//      when tracking it back into the previous image (forward-backward check,
//      Kalal et al. 2010; the backward pass starts at the new pixel minus the
//      predicted displacement) lands more than `fb_threshold_px` from where
//      it started.
//   4. Geometric check: the survivors are undistorted with the Camera to
//      normalized coordinates (x, y), mapped to ideal pixels (fx x + cx,
//      fy y + cy) and a fundamental matrix is fitted between the two images
//      with cv::findFundamentalMat(FM_RANSAC) (7-point minimal solver,
//      Hartley & Zisserman 2004, ch. 11). Points farther than
//      `ransac_threshold_px` (ideal pixels) from their epipolar line are
//      dropped. Skipped below `ransac_min_features` tracks. Between
//      consecutive images this only catches outliers that the background
//      parallax constrains: with little parallax (or a planar / rotating
//      view, where F is degenerate) a wrong F can fit a small independently
//      moving region within the threshold (see the RANSAC test).
//   5. Detection: if fewer than `num_features` remain, FAST-9 corners
//      (Rosten & Drummond 2006, threshold `fast_threshold`, non-maximum
//      suppression) are detected on the normalized image. The image is split
//      into grid_cols x grid_rows cells, each allowed ceil(num_features /
//      cells) features (tracked ones count); FAST runs only on the cells
//      below that quota (each cell grown by 4 px, so the corners equal those
//      of a whole-image detection). Candidates are taken strongest first
//      (FAST score, ties by row then column) into their cell while it is
//      below its quota and the corner is at least `min_pixel_distance` from
//      every tracked and already accepted feature (exact distance, bucket
//      grid) and `border_px` inside the image. If the target is still unmet
//      (texture-poor cells), a second pass detects on the whole image and
//      fills up without the quota. New features get fresh ids (monotonic
//      from 1, never reused).
//   6. Every active feature's observation {t_ns, uv (distorted pixel), xy
//      (undistorted normalized)} is appended to the FeatureDatabase in one
//      batch (AddObservations).
//
// Everything is deterministic for a given sequence of calls (OpenCV's RANSAC
// uses a fixed seed; ties are broken by position). Bad input returns a
// Status; nothing throws out of this class.
//
// Threads: all public methods lock one internal mutex, so ActiveFeatures /
// AddFeature / SetPredictedRotation may be called from another thread while
// Track runs (they wait for it).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/frontend/feature_database.h"
#include "server/estimator/frontend/tracker.h"

namespace nerfvins {

/// Options of KltTracker. Pixel quantities are in pixels of the tracked
/// image; the defaults are tuned for 424x240 (scale the distances with the
/// image width for other resolutions). Key paths in errors: "tracker.<field>".
struct KltTrackerOptions {
  /// Target number of active features per image. [1, 10000].
  int num_features = 200;
  /// FAST-9 intensity threshold (grey levels, after `histogram`). [1, 255].
  int fast_threshold = 20;
  /// Detection grid: the image is split into grid_cols x grid_rows cells;
  /// new features go only to cells holding fewer than ceil(num_features /
  /// cells) (tracked ones count), unless that leaves the target unmet.
  /// [1, 256] each, and cells of at least 8 x 8 px (Create checks it against
  /// the camera). 8 x 5 gives 53 x 48 px cells at 424x240.
  int grid_cols = 8;
  int grid_rows = 5;
  /// A new feature is at least this far (px) from every other feature
  /// (tracked or new) when detected. [0, 1000] (0 disables the check).
  double min_pixel_distance = 10.0;
  /// Coarser pyramid levels above the full-resolution image (OpenCV maxLevel):
  /// 3 means 4 images, 424x240 down to 53x30. [0, 8]. Each level doubles the
  /// largest trackable motion (about window_size / 2 * 2^levels px).
  int pyramid_levels = 3;
  /// LK integration window side (px, square). [5, 63]. Measured at 424x240:
  /// 15 is at least as accurate as 21 (median error 0.071 vs 0.080 px on the
  /// synthetic homography test) and ~20-30% cheaper (bench_tracker.cc).
  int window_size = 15;
  /// LK iterations per pyramid level ([1, 1000]) and the update size (px, > 0)
  /// below which a level has converged.
  int klt_max_iterations = 30;
  double klt_epsilon_px = 0.01;
  /// LK minimum-eigenvalue threshold (OpenCV minEigThreshold: the smallest
  /// eigenvalue of the 2x2 gradient matrix divided by the window area, in
  /// (grey levels / px)^2 / 255^2 units). >= 0.
  double klt_min_eigen_threshold = 1e-4;
  /// "none" | "equalize" | "clahe": photometric normalization before
  /// tracking and detection.
  std::string histogram = "equalize";
  /// CLAHE contrast limit (> 0) and tile grid (tiles per side, >= 1); only
  /// used with histogram = "clahe". Tiles in [1, 64].
  double clahe_clip_limit = 2.0;
  int clahe_tiles = 8;
  /// Forward-backward check: a track is dropped when tracking it back lands
  /// more than this (px) from its previous position. <= 0 disables the check
  /// (and saves the backward LK pass).
  double fb_threshold_px = 0.5;
  /// Features within this many pixels of the image edge are dropped / not
  /// detected. [0, 10000] and < min(width, height) / 4.
  int border_px = 5;
  /// Fundamental-matrix RANSAC: inlier threshold on the distance to the
  /// epipolar line in ideal (undistorted) pixels of this camera, i.e.
  /// ransac_threshold_px / fx in normalized coordinates. > 0.
  double ransac_threshold_px = 1.0;
  /// RANSAC confidence, in (0, 1).
  double ransac_confidence = 0.99;
  /// RANSAC iteration cap. [1, 100000].
  int ransac_max_iterations = 1000;
  /// RANSAC runs only with at least this many tracks (OpenCV falls back to
  /// LMedS below 15). [8, 10000].
  int ransac_min_features = 15;

  /// Checks every field; the message names "tracker.<field>", the rule and
  /// the value ("tracker.num_features must be > 0, got 0").
  Status Validate() const;
};

/// The KLT tracker (see the file comment for the algorithm).
class KltTracker : public Tracker {
 public:
  /// Validates the options and the camera (positive size). The database is
  /// created when none is given.
  static Result<std::unique_ptr<KltTracker>> Create(
      const Camera& camera, const KltTrackerOptions& options,
      std::shared_ptr<FeatureDatabase> database = nullptr);

  /// Tracks into `image` (CV_8UC1, or CV_8UC3 in R,G,B order) of exactly the
  /// camera's size, stamped t_ns (strictly increasing). Errors:
  /// INVALID_ARGUMENT for an empty image, a wrong type or size (the message
  /// names both sizes) or a non-increasing stamp (names both stamps); the
  /// tracker state is unchanged then, but for the SetPredictedRotation hint,
  /// which was for this image and is dropped. TrackerStats::num_rejected_klt also
  /// counts tracks whose pixel could not be undistorted.
  Result<TrackerStats> Track(int64_t t_ns, const cv::Mat& image) override;

  /// The features observed in the latest image, by increasing id (new ids
  /// are always larger, so this is also tracked-then-new order).
  std::vector<ActiveFeature> ActiveFeatures() const override;

  /// Seeds a track at pixel `uv` of the latest image: its observation is
  /// appended at the latest t_ns and it is tracked from the next image on.
  /// FAILED_PRECONDITION before the first image; INVALID_ARGUMENT when uv is
  /// not finite, not `border_px` inside the image or cannot be undistorted.
  Result<FeatureId> AddFeature(const Vec2& uv) override;

  std::shared_ptr<FeatureDatabase> database() const override { return database_; }

  /// Rotation of the camera from the previous to the next image
  /// (p_cam_curr = R_curr_prev p_cam_prev), e.g. from the gyro:
  /// R_cam_imu * R_imu(k+1)_imu(k) * R_imu_cam. Used only by the next Track()
  /// call to predict where the features land; without it the prediction is
  /// the identity (the previous pixel).
  void SetPredictedRotation(const Mat3& R_curr_prev) override;

  /// Forgets the active features and the previous image (the next Track()
  /// detects from scratch). The database and the id counter are kept.
  void Reset();

  const KltTrackerOptions& options() const { return options_; }
  const Camera& camera() const { return camera_; }
  /// Stamp of the latest tracked image (nullopt before the first).
  std::optional<int64_t> last_t_ns() const;

 private:
  enum class Histogram { kNone, kEqualize, kClahe };

  KltTracker(const Camera& camera, const KltTrackerOptions& options, Histogram histogram,
             std::shared_ptr<FeatureDatabase> database);

  Status CheckImage(int64_t t_ns, const cv::Mat& image) const;
  /// Grey + photometric normalization; returns a view valid until the next call.
  cv::Mat Normalize(const cv::Mat& image);
  /// Step 3 + 4: tracks prev_* into curr_pyr_, compacting the active lists.
  void TrackExisting(TrackerStats* stats);
  /// Step 5 on `grey`.
  void DetectNew(const cv::Mat& grey, TrackerStats* stats);
  bool Undistort(const cv::Point2f& uv, Vec2* xy) const;

  const Camera camera_;
  const KltTrackerOptions options_;
  const Histogram histogram_;
  const std::shared_ptr<FeatureDatabase> database_;
  cv::Ptr<cv::CLAHE> clahe_;

  mutable std::mutex mu_;
  FeatureId next_id_ = 1;
  std::optional<int64_t> last_t_ns_;
  std::optional<Mat3> R_curr_prev_;

  // Active features of the latest image (parallel arrays).
  std::vector<FeatureId> ids_;
  std::vector<cv::Point2f> uv_;
  std::vector<Vec2> xy_;

  // Image buffers reused between frames.
  cv::Mat grey_buffer_;
  cv::Mat normalized_buffer_;
  std::vector<cv::Mat> prev_pyr_;
  std::vector<cv::Mat> curr_pyr_;

  // Scratch (kept to avoid per-frame allocation).
  std::vector<cv::Point2f> pred_uv_;
  std::vector<cv::Point2f> next_uv_;
  std::vector<cv::Point2f> back_uv_;
  std::vector<unsigned char> status_;
  std::vector<float> err_;
  std::vector<cv::KeyPoint> keypoints_;
};

}  // namespace nerfvins
