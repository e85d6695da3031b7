// Texture-richness measurements of a (simulated) ASL dataset: how many
// corners FAST and ORB find per frame, how well they are spread, and how long
// KLT tracks survive. Used to check that the simulator's world is trackable
// everywhere the camera looks (nerfvins-sim-texture-stats).
//
// Definitions (grey images as stored, no resizing):
//   * FAST: cv::FAST, threshold `fast_threshold` (20), non-max suppression;
//     mean / minimum corners per frame, and the fraction of the cells of a
//     grid_cols x grid_rows grid that hold >= 1 corner (spread).
//   * ORB: cv::ORB (nfeatures orb_max_features) keypoints per frame.
//   * KLT: every `klt_window_stride` frames a window of `klt_window` frames
//     starts: up to `klt_features` cv::goodFeaturesToTrack corners (quality
//     0.01, min distance 8 px) on its first frame are tracked forward frame to
//     frame with cv::calcOpticalFlowPyrLK (21 x 21, 3 levels); a track ends
//     when the forward or the backward flow fails, the forward-backward error
//     exceeds `fb_threshold_px`, or the point leaves the image. A feature's
//     track length is the number of frames it is seen in, including the first
//     (so at most klt_window). Reported: the mean over all features and the
//     fraction that survive the whole window.
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"

namespace nerfvins::sim {

struct TextureStatsOptions {
  std::string dataset_dir;       ///< folder holding mav0/ (or mav0/ itself)
  int frame_stride = 1;          ///< FAST/ORB on every n-th frame, >= 1
  int max_frames = 0;            ///< use only the first n frames (0 = all)
  int fast_threshold = 20;       ///< cv::FAST threshold, [1, 255]
  int grid_cols = 8;             ///< spread grid, >= 1
  int grid_rows = 6;             ///< spread grid, >= 1
  int orb_max_features = 1000;   ///< cv::ORB nfeatures, >= 1
  int klt_features = 200;        ///< corners per KLT window, >= 1
  int klt_window = 30;           ///< frames per KLT window, >= 2
  int klt_window_stride = 30;    ///< frames between window starts, >= 1
  double fb_threshold_px = 1.0;  ///< forward-backward error limit, > 0

  Status Validate() const;
};

struct TextureStats {
  int frames = 0;          ///< frames measured with FAST/ORB
  double fast_mean = 0.0;  ///< FAST corners per frame
  int fast_min = 0;
  double fast_grid_coverage = 0;  ///< mean fraction of grid cells with >= 1 FAST corner
  double orb_mean = 0.0;          ///< ORB keypoints per frame
  int klt_windows = 0;
  double klt_features_mean = 0.0;      ///< corners detected per window
  double klt_track_length_mean = 0.0;  ///< frames, capped at klt_window
  double klt_full_fraction = 0.0;      ///< tracks that last the whole window

  std::string Table() const;  ///< a small text table
};

Result<TextureStats> ComputeTextureStats(const TextureStatsOptions& options);

}  // namespace nerfvins::sim
