#include "tools/sim/texture_stats.h"

#include <algorithm>
#include <cstdio>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <sstream>

#include "server/sensor/io.h"

namespace nerfvins::sim {
namespace {

Result<cv::Mat> ReadGray(const std::string& path) {
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    return DataLossError(path + ": cannot read image: " + e.what());
  }
  if (img.empty()) return DataLossError(path + ": cannot read image");
  return img;
}

}  // namespace

Status TextureStatsOptions::Validate() const {
  if (dataset_dir.empty()) return InvalidArgumentError("texture_stats.dataset_dir is required");
  if (frame_stride < 1)
    return InvalidArgumentError("texture_stats.frame_stride must be >= 1, got " +
                                std::to_string(frame_stride));
  if (max_frames < 0)
    return InvalidArgumentError("texture_stats.max_frames must be >= 0, got " +
                                std::to_string(max_frames));
  if (fast_threshold < 1 || fast_threshold > 255)
    return InvalidArgumentError("texture_stats.fast_threshold must be in [1, 255], got " +
                                std::to_string(fast_threshold));
  if (grid_cols < 1 || grid_rows < 1)
    return InvalidArgumentError("texture_stats.grid must be >= 1 x 1");
  if (orb_max_features < 1)
    return InvalidArgumentError("texture_stats.orb_max_features must be >= 1");
  if (klt_features < 1) return InvalidArgumentError("texture_stats.klt_features must be >= 1");
  if (klt_window < 2)
    return InvalidArgumentError("texture_stats.klt_window must be >= 2, got " +
                                std::to_string(klt_window));
  if (klt_window_stride < 1)
    return InvalidArgumentError("texture_stats.klt_window_stride must be >= 1");
  if (!(fb_threshold_px > 0.0))
    return InvalidArgumentError("texture_stats.fb_threshold_px must be > 0");
  return Status::Ok();
}

std::string TextureStats::Table() const {
  char buf[1024];
  std::snprintf(buf, sizeof(buf),
                "| measure                              | value    |\n"
                "|--------------------------------------|----------|\n"
                "| frames measured                      | %8d |\n"
                "| FAST corners / frame (thr 20, NMS)   | %8.1f |\n"
                "| FAST corners, worst frame            | %8d |\n"
                "| FAST grid coverage (cells with >= 1) | %7.1f%% |\n"
                "| ORB keypoints / frame                | %8.1f |\n"
                "| KLT windows                          | %8d |\n"
                "| KLT corners / window                 | %8.1f |\n"
                "| KLT mean track length (frames)       | %8.2f |\n"
                "| KLT tracks surviving the window      | %7.1f%% |\n",
                frames, fast_mean, fast_min, 100.0 * fast_grid_coverage, orb_mean, klt_windows,
                klt_features_mean, klt_track_length_mean, 100.0 * klt_full_fraction);
  return buf;
}

Result<TextureStats> ComputeTextureStats(const TextureStatsOptions& o) {
  NV_RETURN_IF_ERROR(o.Validate());
  AslReadOptions ro;
  ro.read_groundtruth = false;
  NV_ASSIGN_OR_RETURN(AslDataset ds, ReadAslDataset(o.dataset_dir, ro));
  std::vector<ImageRecord> frames = ds.cam0;
  if (o.max_frames > 0 && static_cast<int>(frames.size()) > o.max_frames)
    frames.resize(o.max_frames);
  if (frames.size() < 2)
    return FailedPreconditionError(o.dataset_dir + ": needs >= 2 camera frames, got " +
                                   std::to_string(frames.size()));

  TextureStats s;
  s.fast_min = 1 << 30;
  try {
    // ---- FAST / ORB ----
    cv::Ptr<cv::ORB> orb = cv::ORB::create(o.orb_max_features);
    double fast_sum = 0.0, orb_sum = 0.0, cov_sum = 0.0;
    for (size_t i = 0; i < frames.size(); i += o.frame_stride) {
      NV_ASSIGN_OR_RETURN(cv::Mat img, ReadGray(frames[i].path));
      std::vector<cv::KeyPoint> kps;
      cv::FAST(img, kps, o.fast_threshold, /*nonmaxSuppression=*/true);
      std::vector<int> cells(o.grid_cols * o.grid_rows, 0);
      for (const auto& k : kps) {
        const int cx = std::min(o.grid_cols - 1, static_cast<int>(k.pt.x * o.grid_cols / img.cols));
        const int cy = std::min(o.grid_rows - 1, static_cast<int>(k.pt.y * o.grid_rows / img.rows));
        cells[cy * o.grid_cols + cx]++;
      }
      const int covered =
          static_cast<int>(std::count_if(cells.begin(), cells.end(), [](int c) { return c > 0; }));
      std::vector<cv::KeyPoint> orb_kps;
      orb->detect(img, orb_kps);
      fast_sum += kps.size();
      s.fast_min = std::min(s.fast_min, static_cast<int>(kps.size()));
      cov_sum += static_cast<double>(covered) / cells.size();
      orb_sum += orb_kps.size();
      ++s.frames;
    }
    s.fast_mean = fast_sum / s.frames;
    s.fast_grid_coverage = cov_sum / s.frames;
    s.orb_mean = orb_sum / s.frames;

    // ---- KLT windows ----
    double len_sum = 0.0, feat_sum = 0.0;
    long n_tracks = 0, n_full = 0;
    const int W = o.klt_window;
    for (size_t start = 0; start + W <= frames.size(); start += o.klt_window_stride) {
      NV_ASSIGN_OR_RETURN(cv::Mat prev, ReadGray(frames[start].path));
      std::vector<cv::Point2f> pts;
      cv::goodFeaturesToTrack(prev, pts, o.klt_features, 0.01, 8.0);
      if (pts.empty()) {
        ++s.klt_windows;
        continue;
      }
      std::vector<int> length(pts.size(), 1);
      std::vector<bool> alive(pts.size(), true);
      for (int f = 1; f < W; ++f) {
        NV_ASSIGN_OR_RETURN(cv::Mat next, ReadGray(frames[start + f].path));
        std::vector<int> idx;
        std::vector<cv::Point2f> cur;
        for (size_t k = 0; k < pts.size(); ++k) {
          if (alive[k]) {
            idx.push_back(static_cast<int>(k));
            cur.push_back(pts[k]);
          }
        }
        if (cur.empty()) break;
        std::vector<cv::Point2f> fwd, bwd;
        std::vector<uchar> st_f, st_b;
        std::vector<float> err;
        const cv::Size win(21, 21);
        const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01);
        cv::calcOpticalFlowPyrLK(prev, next, cur, fwd, st_f, err, win, 3, crit);
        cv::calcOpticalFlowPyrLK(next, prev, fwd, bwd, st_b, err, win, 3, crit);
        for (size_t j = 0; j < cur.size(); ++j) {
          const int k = idx[j];
          const cv::Point2f& p = fwd[j];
          const bool inside = p.x >= 0 && p.y >= 0 && p.x <= next.cols - 1 && p.y <= next.rows - 1;
          const double fb = cv::norm(bwd[j] - cur[j]);
          if (st_f[j] && st_b[j] && inside && fb <= o.fb_threshold_px) {
            pts[k] = p;
            length[k]++;
          } else {
            alive[k] = false;
          }
        }
        prev = next;
      }
      for (size_t k = 0; k < pts.size(); ++k) {
        len_sum += length[k];
        if (length[k] >= W) ++n_full;
      }
      n_tracks += static_cast<long>(pts.size());
      feat_sum += pts.size();
      ++s.klt_windows;
    }
    if (s.klt_windows > 0) s.klt_features_mean = feat_sum / s.klt_windows;
    if (n_tracks > 0) {
      s.klt_track_length_mean = len_sum / n_tracks;
      s.klt_full_fraction = static_cast<double>(n_full) / n_tracks;
    }
  } catch (const cv::Exception& e) {
    return InternalError(std::string("texture stats: OpenCV error: ") + e.what());
  }
  return s;
}

}  // namespace nerfvins::sim
