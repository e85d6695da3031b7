// Descriptor matching and geometric verification for the map update
// (NeRF-VINS, Katragadda et al. 2023, section III-C, step 2): features of the
// live image are matched to features of the image rendered from the prior map,
// and the matches are checked against the KNOWN relative pose of the two
// cameras (the renderer is asked for a view 10 cm beside the camera estimate,
// so T_cam_render is known up to the estimator's uncertainty).
//
// Pure OpenCV + Eigen: no plugins, no dlopen, no global state.
//
// 1. MatchDescriptors: brute force nearest neighbours by the descriptor's norm
//      binary (CV_8U rows, cv::NORM_HAMMING): popcount of XOR over 64-bit words
//      float  (CV_32F rows, cv::NORM_L2):     ||q - t||^2 = |q|^2 + |t|^2 - 2 q.t,
//                                             the q.t block by an Eigen GEMM
//    then Lowe's ratio test (Lowe 2004, section 7.1) d1 < ratio * d2 on the
//    two nearest train descriptors of each query, an optional absolute
//    distance cap, and the mutual (cross) check: the query must also be the
//    nearest query of its train descriptor. Row blocks of the query run in
//    parallel (cv::parallel_for_); the result does not depend on the thread
//    count (ties go to the lowest index).
//
// 2. CheckEpipolarKnownPose: with T_query_train = (R, t) known,
//      p_query = R p_train + t,   E = [t]x R,   x_q^T E x_t = 0
//    (Hartley & Zisserman 2004, eq. 9.12) for the undistorted normalized
//    coordinates x = (x, y, 1) of each camera (Camera::UndistortToNormalized).
//    The error of a match is the larger of its two point-to-epipolar-line
//    distances in undistorted pixels:
//      F = K_q^-T E K_t^-1,  l_q = F u_t (line in the query image),
//      l_t = F^T u_q (line in the train image),
//      error = max(|u_q^T F u_t| / |l_q[0:2]|, |u_q^T F u_t| / |l_t[0:2]|),
//    where u = K x are the ideal (undistorted) pixel coordinates of each
//    camera (K = its fx, fy, cx, cy).
//    For a baseline |t| below min_baseline the epipolar geometry degenerates
//    (E -> 0); the pure-rotation transfer error |u_q - pi(K_q R x_t)| (and the
//    reverse) is used instead.
//
// 3. CheckFundamentalRansac: the fallback when the relative pose is not
//    trusted: RANSAC on the fundamental matrix (cv::findFundamentalMat,
//    FM_RANSAC, deterministic) on the same undistorted pixel coordinates, with
//    the same symmetric error.
//
// Frames: "query" and "train" are the two images of a match (DescriptorMatch
// ::query indexes the query set). For the map update, query = the live camera
// ("cam") and train = the rendered view ("render"), so T_query_train =
// T_cam_render. Pixels: (0, 0) is the centre of the top-left pixel.
#pragma once

#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/interfaces/descriptor.h"

namespace nerfvins {

// ---------------------------------------------------------------------------
// Descriptor matching
// ---------------------------------------------------------------------------

struct MatcherOptions {
  /// Lowe's ratio test: a match is kept if d1 < ratio * d2 (d1, d2 the
  /// distances to the nearest and second-nearest train descriptor; for
  /// Hamming in bits, for L2 in descriptor units). Range (0, 1]; 1 keeps every
  /// nearest neighbour whose distance is strictly below the second's. A query
  /// with a single train descriptor has no second neighbour and passes.
  double ratio = 0.8;
  /// Mutual (cross) check: keep (q, t) only if q is also the nearest query of t.
  bool mutual_check = true;
  /// Absolute cap on d1 (Hamming bits or L2 distance); <= 0 disables. Range
  /// [0, inf).
  double max_distance = 0.0;
  /// Worker stripes for cv::parallel_for_: 0 = OpenCV's thread count
  /// (cv::getNumThreads()), 1 = run on the calling thread. Range [0, 256].
  int threads = 0;

  /// "matcher.ratio must be in (0, 1], got 1.5".
  Status Validate(const std::string& key_path = "matcher") const;
};

/// One match: rows of the query and train descriptor matrices.
struct DescriptorMatch {
  int query = -1;
  int train = -1;
  float distance = 0.0f;  ///< d1: Hamming bits or L2 distance
  /// d2, the second-nearest train distance (+inf if there is none).
  float second_distance = std::numeric_limits<float>::infinity();
};

/// Counters of one MatchDescriptors call.
struct MatchStats {
  int num_query = 0;
  int num_train = 0;
  int rejected_ratio = 0;     ///< failed the ratio test
  int rejected_distance = 0;  ///< passed the ratio test, d1 > max_distance
  int rejected_mutual = 0;    ///< passed both, not mutual nearest neighbours
  int matches = 0;            ///< returned
};

/// Matches every query row against every train row.
///   query, train: CV_8UC1 with norm_type cv::NORM_HAMMING, or CV_32FC1 with
///                 cv::NORM_L2; the same number of columns; either may be
///                 empty (no matches). Non-continuous matrices are accepted.
/// Returns matches sorted by query index. INVALID_ARGUMENT names the mismatch
/// (type, columns, norm); the options are validated.
Result<std::vector<DescriptorMatch>> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                                      int norm_type,
                                                      const MatcherOptions& options = {},
                                                      MatchStats* stats = nullptr);

/// MatchDescriptors on two FeatureSets (their norm types must agree).
Result<std::vector<DescriptorMatch>> MatchFeatures(const FeatureSet& query, const FeatureSet& train,
                                                   const MatcherOptions& options = {},
                                                   MatchStats* stats = nullptr);

// ---------------------------------------------------------------------------
// Geometric verification
// ---------------------------------------------------------------------------

struct EpipolarCheckOptions {
  /// A match is an inlier if its symmetric epipolar error is <= this, in
  /// undistorted pixels. Range (0, 1000].
  double max_error_px = 2.0;
  /// Below this baseline |t| (in the units of T_query_train, metres) the
  /// pure-rotation transfer error is used. Range [0, inf).
  double min_baseline = 1e-6;

  Status Validate(const std::string& key_path = "epipolar") const;
};

struct FundamentalRansacOptions {
  /// RANSAC inlier threshold on the symmetric epipolar error, undistorted
  /// pixels. Range (0, 1000].
  double threshold_px = 1.5;
  /// Probability that the returned model is outlier-free. Range (0, 1).
  double confidence = 0.999;
  /// RANSAC iterations. Range [1, 1000000].
  int max_iterations = 2000;
  /// Fewer correspondences than this is FAILED_PRECONDITION. Range [8, inf).
  int min_matches = 8;

  Status Validate(const std::string& key_path = "ransac") const;
};

/// Per-match outcome of a geometric check.
struct GeometricCheckResult {
  std::vector<uint8_t> inliers;   ///< one per correspondence, 1 = inlier
  std::vector<double> errors_px;  ///< symmetric error; +inf where a pixel could not be undistorted
  int num_inliers = 0;
  /// The fundamental matrix in undistorted pixels (u_q^T F u_t = 0): from the
  /// known pose (CheckEpipolarKnownPose, zero for the pure-rotation case) or
  /// the RANSAC estimate.
  Mat3 F_query_train = Mat3::Zero();
  bool pure_rotation = false;  ///< the pure-rotation transfer error was used
};

/// Checks correspondences uv_query[i] <-> uv_train[i] (distorted pixels of
/// each camera) against the known relative pose T_query_train.
/// INVALID_ARGUMENT if the sizes differ or the options are invalid.
Result<GeometricCheckResult> CheckEpipolarKnownPose(const std::vector<Vec2>& uv_query,
                                                    const Camera& camera_query,
                                                    const std::vector<Vec2>& uv_train,
                                                    const Camera& camera_train,
                                                    const SE3d& T_query_train,
                                                    const EpipolarCheckOptions& options = {});

/// The same for descriptor matches between two keypoint sets (INVALID_ARGUMENT
/// if a match indexes outside its set). The result has one entry per match.
Result<GeometricCheckResult> CheckEpipolarKnownPose(
    const std::vector<cv::KeyPoint>& keypoints_query, const Camera& camera_query,
    const std::vector<cv::KeyPoint>& keypoints_train, const Camera& camera_train,
    const std::vector<DescriptorMatch>& matches, const SE3d& T_query_train,
    const EpipolarCheckOptions& options = {});

/// RANSAC on the fundamental matrix (no pose needed). FAILED_PRECONDITION if
/// there are fewer than options.min_matches usable (undistortable)
/// correspondences or RANSAC finds no model; INVALID_ARGUMENT for mismatched
/// sizes or invalid options.
Result<GeometricCheckResult> CheckFundamentalRansac(const std::vector<Vec2>& uv_query,
                                                    const Camera& camera_query,
                                                    const std::vector<Vec2>& uv_train,
                                                    const Camera& camera_train,
                                                    const FundamentalRansacOptions& options = {});

/// The same for descriptor matches between two keypoint sets.
Result<GeometricCheckResult> CheckFundamentalRansac(
    const std::vector<cv::KeyPoint>& keypoints_query, const Camera& camera_query,
    const std::vector<cv::KeyPoint>& keypoints_train, const Camera& camera_train,
    const std::vector<DescriptorMatch>& matches, const FundamentalRansacOptions& options = {});

/// The matches whose inlier flag is set (inliers.size() must equal
/// matches.size(); extra/missing flags count as outliers).
std::vector<DescriptorMatch> SelectInliers(const std::vector<DescriptorMatch>& matches,
                                           const std::vector<uint8_t>& inliers);

/// Symmetric epipolar error of one correspondence in undistorted pixels under
/// the fundamental matrix F (u_q^T F u_t = 0); +inf for a degenerate line.
double SymmetricEpipolarErrorPx(const Mat3& F_query_train, const Vec2& u_query,
                                const Vec2& u_train);

}  // namespace nerfvins
