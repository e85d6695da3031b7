// The single-shot relocalization baseline of paper_eval's Table II: no
// filter, every evaluated frame is localized on its own against the map.
//
// For every `every_n`-th image of a dataset that has a VIO pose:
//   1. the prior: the VIO estimate T_world_imu(t_imu) (t_imu = t_cam +
//      time_offset), T_world_cam = T_world_imu * T_imu_cam; the map frame is
//      the world frame (the maps of paper_eval are built from ground truth in
//      the simulator's world, so T_map_world = identity);
//   2. the `k_nearest` keyframes of the keyframe map (transforms.json) with
//      the smallest score |p_kf - p_cam| [m] + angle(z_kf, z_cam) [rad] (the
//      renderer_keyframe score with its default weights; keyframes whose
//      optical axis is more than max_angle_deg away are not used);
//   3. for each: render RGB + depth AT THE KEYFRAME'S POSE with a renderer
//      that gives depth (mesh, or nerf), with the keyframe camera;
//   4. detect + describe the live (grey) and the rendered image with the
//      descriptor plugin (ORB), match (ratio test + mutual check,
//      server/estimator/map/matcher.h);
//   5. back-project every matched rendered keypoint with its z-depth d:
//          p_map = T_map_kf * (d / b_z * b),   b = Unproject(u_render),
//      undistort the live keypoints to normalized coordinates and solve
//      cv::solvePnPRansac (K = I, reprojection threshold ransac_reproj_px /
//      f_x in normalized units); keep the keyframe with the most inliers;
//   6. T_map_cam = (R, t)^-1, T_world_imu = T_map_cam * T_imu_cam^-1, and its
//      error against the ground truth at t_imu.
// A frame fails when there is no solution (no keyframe, render or matching
// error, fewer than 6 usable correspondences, PnP failure), when the best
// solution has fewer than min_inliers inliers, or when its error exceeds
// max_error_cm or max_error_deg.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins::bench {

struct RelocOptions {
  std::string dataset_dir;          ///< ASL folder (mav0/, kalibr_imucam_chain.yaml). Required.
  std::string vio_trajectory_path;  ///< TUM IMU poses of a VIO run on the dataset. Required.
  std::string
      keyframe_map_dir;        ///< map folder whose transforms.json gives the keyframes. Required.
  std::string render_map_dir;  ///< map folder the renderer loads (mesh or nerf). Required.
  std::string renderer = "mesh";   ///< renderer plugin; must return depth
  std::string descriptor = "orb";  ///< descriptor plugin
  std::string descriptor_config;   ///< its YAML ("" = defaults)
  std::vector<std::string> plugin_dirs;
  int every_n = 10;               ///< evaluate every n-th image, >= 1
  int k_nearest = 3;              ///< keyframes tried per frame, >= 1
  double max_angle_deg = 60;      ///< keyframe eligibility, (0, 180]
  int max_features = 1000;        ///< per image, >= 1
  double ratio = 0.8;             ///< matcher ratio test, (0, 1]
  double ransac_reproj_px = 3.0;  ///< PnP RANSAC threshold, pixels, > 0
  int ransac_iterations = 500;    ///< >= 1
  int min_inliers = 15;           ///< fewer: the frame fails
  double max_error_cm = 10.0;     ///< larger: the frame fails
  double max_error_deg = 5.0;

  Status Validate() const;
};

/// Why a frame failed ("" = success).
struct RelocFrame {
  int64_t t_cam_ns = 0;
  double t_imu_s = 0;    ///< stamp of the pose (IMU clock, like the VIO output)
  bool solved = false;   ///< PnP gave a pose (maybe with too few inliers)
  bool success = false;  ///< solved, >= min_inliers, error within bounds
  std::string failure;   ///< "no keyframe" | "render" | "matching" | "pnp" | "inliers" | "error"
  int keyframe = -1;     ///< index (transforms.json order) of the best keyframe
  int matches = 0;       ///< of the best keyframe
  int inliers = 0;
  double err_cm = -1;  ///< vs ground truth (solved frames)
  double err_deg = -1;
  double ms = 0;     ///< wall time of the whole frame (3 renders, 4 extractions, PnP)
  SE3d T_world_imu;  ///< the solution (solved frames)
};

struct RelocResult {
  std::vector<RelocFrame> frames;
  int evaluated = 0;
  int solved = 0;
  int succeeded = 0;
  int fail_no_solution = 0;  ///< no keyframe / render / matching / pnp
  int fail_inliers = 0;
  int fail_error = 0;
  double failure_rate = 0;  ///< (evaluated - succeeded) / evaluated
  double median_ms = 0;     ///< per evaluated frame that had keyframes to try
  std::string renderer, descriptor;
  /// Successful frames only, as TUM poses (IMU, world).
  std::vector<StampedPose> SuccessfulPoses() const;
};

/// Runs the baseline (see the file comment). Errors: bad options, unreadable
/// inputs, plugins that cannot be loaded, a renderer without depth.
Result<RelocResult> RunRelocBaseline(const RelocOptions& options);

}  // namespace nerfvins::bench
