#include "tools/paper_eval/reloc_baseline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>

#include "nerfvins/sdk/map_folder.h"
#include "server/estimator/map/matcher.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"

namespace nerfvins::bench {
namespace fs = std::filesystem;

Status RelocOptions::Validate() const {
  if (dataset_dir.empty()) return InvalidArgumentError("reloc.dataset_dir is required");
  if (vio_trajectory_path.empty())
    return InvalidArgumentError("reloc.vio_trajectory_path is required");
  if (keyframe_map_dir.empty()) return InvalidArgumentError("reloc.keyframe_map_dir is required");
  if (render_map_dir.empty()) return InvalidArgumentError("reloc.render_map_dir is required");
  if (renderer.empty() || descriptor.empty())
    return InvalidArgumentError("reloc.renderer and reloc.descriptor are required");
  if (every_n < 1)
    return InvalidArgumentError("reloc.every_n must be >= 1, got " + std::to_string(every_n));
  if (k_nearest < 1)
    return InvalidArgumentError("reloc.k_nearest must be >= 1, got " + std::to_string(k_nearest));
  if (!(max_angle_deg > 0 && max_angle_deg <= 180))
    return InvalidArgumentError("reloc.max_angle_deg must be in (0, 180]");
  if (max_features < 1) return InvalidArgumentError("reloc.max_features must be >= 1");
  if (!(ratio > 0 && ratio <= 1)) return InvalidArgumentError("reloc.ratio must be in (0, 1]");
  if (!(ransac_reproj_px > 0)) return InvalidArgumentError("reloc.ransac_reproj_px must be > 0");
  if (ransac_iterations < 1) return InvalidArgumentError("reloc.ransac_iterations must be >= 1");
  if (min_inliers < 4) return InvalidArgumentError("reloc.min_inliers must be >= 4");
  if (!(max_error_cm > 0) || !(max_error_deg > 0))
    return InvalidArgumentError("reloc.max_error_* must be > 0");
  return Status::Ok();
}

std::vector<StampedPose> RelocResult::SuccessfulPoses() const {
  std::vector<StampedPose> out;
  for (const RelocFrame& f : frames) {
    if (!f.success) continue;
    StampedPose p;
    p.t_s = f.t_imu_s;
    p.T_world_body = f.T_world_imu;
    out.push_back(p);
  }
  return out;
}

namespace {

/// The VIO pose nearest to t_s within 2 ms.
std::optional<SE3d> VioAt(const std::vector<StampedPose>& vio, double t_s) {
  auto it = std::lower_bound(vio.begin(), vio.end(), t_s,
                             [](const StampedPose& p, double t) { return p.t_s < t; });
  const StampedPose* best = nullptr;
  if (it != vio.end()) best = &*it;
  if (it != vio.begin() && (!best || std::abs((it - 1)->t_s - t_s) < std::abs(best->t_s - t_s)))
    best = &*(it - 1);
  if (!best || std::abs(best->t_s - t_s) > 2e-3) return std::nullopt;
  return best->T_world_body;
}

double AngleDeg(const Quat& a, const Quat& b) { return a.angularDistance(b) * 180.0 / M_PI; }

/// Depth at a pixel (nearest sample); 0 when unknown.
float DepthAt(const cv::Mat& depth, const cv::Point2f& uv) {
  const int x = static_cast<int>(std::lround(uv.x));
  const int y = static_cast<int>(std::lround(uv.y));
  if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows) return 0.0f;
  const float d = depth.at<float>(y, x);
  return std::isfinite(d) && d > 0 ? d : 0.0f;
}

struct Attempt {
  bool solved = false;
  std::string failure;
  int matches = 0;
  int inliers = 0;
  SE3d T_map_cam;
};

}  // namespace

Result<RelocResult> RunRelocBaseline(const RelocOptions& o) {
  NV_RETURN_IF_ERROR(o.Validate());
  AslReadOptions read;
  read.read_groundtruth = true;
  NV_ASSIGN_OR_RETURN(AslDataset data, ReadAslDataset(o.dataset_dir, read));
  if (data.groundtruth.empty())
    return InvalidArgumentError(o.dataset_dir + ": the baseline needs ground truth");
  NV_ASSIGN_OR_RETURN(
      CameraCalibration calib,
      ReadKalibrCamchain((fs::path(o.dataset_dir) / "kalibr_imucam_chain.yaml").string()));
  NV_ASSIGN_OR_RETURN(std::vector<StampedPose> vio, ReadTumTrajectory(o.vio_trajectory_path));
  if (vio.empty()) return InvalidArgumentError(o.vio_trajectory_path + ": no poses");
  std::sort(vio.begin(), vio.end(),
            [](const StampedPose& a, const StampedPose& b) { return a.t_s < b.t_s; });
  const std::string tj = (fs::path(o.keyframe_map_dir) / "transforms.json").string();
  NV_ASSIGN_OR_RETURN(map::TransformsJson kf, map::ReadTransformsJson(tj));
  if (kf.frames.empty()) return InvalidArgumentError(tj + ": no keyframes");

  PluginHostOptions host_options;
  host_options.search_dirs = o.plugin_dirs;
  NV_ASSIGN_OR_RETURN(PluginHost host, PluginHost::Create(host_options));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<PluginRenderer> renderer, host.CreateRenderer(o.renderer));
  NV_RETURN_IF_ERROR(renderer->LoadMap(o.render_map_dir)
                         .WithContext("reloc: renderer '" + o.renderer + "' load_map"));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<PluginDescriptorExtractor> descriptor,
                      host.CreateDescriptor(o.descriptor, o.descriptor_config));

  MatcherOptions mopts;
  mopts.ratio = o.ratio;
  mopts.mutual_check = true;
  const SE3d T_cam_imu = calib.T_imu_cam.inverse();
  const int64_t td_ns = static_cast<int64_t>(std::llround(calib.time_offset_s * 1e9));
  const double cos_max = std::cos(o.max_angle_deg * M_PI / 180.0);
  const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  const double reproj = o.ransac_reproj_px / calib.camera.fx();

  RelocResult result;
  result.renderer = o.renderer;
  result.descriptor = o.descriptor;
  std::vector<double> frame_ms;
  int with_pose = 0;
  for (const ImageRecord& rec : data.cam0) {
    const int64_t t_imu_ns = rec.t_ns + td_ns;
    const double t_imu_s = NsToSec(t_imu_ns);
    const std::optional<SE3d> T_world_imu_vio = VioAt(vio, t_imu_s);
    if (!T_world_imu_vio) continue;
    if (with_pose++ % o.every_n != 0) continue;
    const std::optional<SE3d> T_world_imu_gt = GroundTruthPoseAt(data.groundtruth, t_imu_ns);
    if (!T_world_imu_gt) continue;
    const auto t0 = std::chrono::steady_clock::now();
    RelocFrame frame;
    frame.t_cam_ns = rec.t_ns;
    frame.t_imu_s = t_imu_s;

    // 1-2: the nearest keyframes to the prior.
    const SE3d T_map_cam_prior = *T_world_imu_vio * calib.T_imu_cam;
    const Vec3 z_prior = T_map_cam_prior.R().col(2);
    std::vector<std::pair<double, int>> scored;
    for (size_t i = 0; i < kf.frames.size(); ++i) {
      const SE3d& T = kf.frames[i].T_map_cam;
      const double c = std::clamp(T.R().col(2).dot(z_prior), -1.0, 1.0);
      if (c < cos_max) continue;
      scored.emplace_back((T.p() - T_map_cam_prior.p()).norm() + std::acos(c), static_cast<int>(i));
    }
    std::sort(scored.begin(), scored.end());
    if (scored.size() > static_cast<size_t>(o.k_nearest)) scored.resize(o.k_nearest);

    Attempt best;
    best.failure = scored.empty() ? "no keyframe" : "";
    if (!scored.empty()) {
      const cv::Mat live = cv::imread(rec.path, cv::IMREAD_GRAYSCALE);
      if (live.empty()) return DataLossError(rec.path + ": cannot read the image");
      Result<FeatureSet> live_features =
          descriptor->DetectAndDescribe(live, cv::Mat(), o.max_features);
      if (!live_features.ok()) return live_features.status().WithContext(rec.path + ": live image");
      std::string last_failure;
      for (const auto& [score, idx] : scored) {
        (void)score;
        const map::MapFrame& key = kf.frames[idx];
        Result<RenderedView> view = renderer->Render(key.T_map_cam, kf.camera);
        if (!view.ok()) {
          last_failure = "render";
          continue;
        }
        if (view->depth.empty()) {
          return FailedPreconditionError("reloc: renderer '" + o.renderer +
                                         "' returned no depth (the baseline needs depth)");
        }
        Result<FeatureSet> rendered =
            descriptor->DetectAndDescribe(view->rgb, cv::Mat(), o.max_features);
        if (!rendered.ok())
          return rendered.status().WithContext("reloc: rendered keyframe " + std::to_string(idx));
        Result<std::vector<DescriptorMatch>> matches =
            MatchFeatures(*live_features, *rendered, mopts);
        if (!matches.ok())
          return matches.status().WithContext("reloc: matching keyframe " + std::to_string(idx));
        std::vector<cv::Point3f> object;
        std::vector<cv::Point2f> image;
        for (const DescriptorMatch& m : *matches) {
          const cv::Point2f& ur = rendered->keypoints[m.train].pt;
          const float d = DepthAt(view->depth, ur);
          if (d <= 0) continue;
          Vec3 b;
          if (!view->camera.Unproject(Vec2(ur.x, ur.y), &b) || b.z() <= 1e-9) continue;
          const Vec3 p_map = view->T_map_rendered * (b * (d / b.z()));
          const cv::Point2f& ul = live_features->keypoints[m.query].pt;
          Vec2 xy;
          if (!calib.camera.UndistortToNormalized(Vec2(ul.x, ul.y), &xy)) continue;
          object.emplace_back(static_cast<float>(p_map.x()), static_cast<float>(p_map.y()),
                              static_cast<float>(p_map.z()));
          image.emplace_back(static_cast<float>(xy.x()), static_cast<float>(xy.y()));
        }
        Attempt a;
        a.matches = static_cast<int>(matches->size());
        if (object.size() < 6) {
          a.failure = "matching";
        } else {
          cv::Mat rvec, tvec;
          std::vector<int> inliers;
          bool ok = false;
          try {
            ok = cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false,
                                    o.ransac_iterations, static_cast<float>(reproj), 0.999, inliers,
                                    cv::SOLVEPNP_EPNP);
          } catch (const cv::Exception&) {
            ok = false;
          }
          if (!ok || inliers.size() < 4) {
            a.failure = "pnp";
          } else {
            // Refine on the inliers (Levenberg-Marquardt on the reprojection error).
            std::vector<cv::Point3f> oi;
            std::vector<cv::Point2f> ii;
            for (int i : inliers) {
              oi.push_back(object[i]);
              ii.push_back(image[i]);
            }
            try {
              cv::solvePnPRefineLM(oi, ii, K, cv::noArray(), rvec, tvec);
            } catch (const cv::Exception&) {
            }
            cv::Mat Rcv;
            cv::Rodrigues(rvec, Rcv);
            Mat3 R_cam_map;
            for (int r = 0; r < 3; ++r)
              for (int c = 0; c < 3; ++c) R_cam_map(r, c) = Rcv.at<double>(r, c);
            const Vec3 p_cam_map(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
            if (!R_cam_map.allFinite() || !p_cam_map.allFinite()) {
              a.failure = "pnp";
            } else {
              a.solved = true;
              a.inliers = static_cast<int>(inliers.size());
              a.T_map_cam = SE3d(R_cam_map, p_cam_map).inverse();
            }
          }
        }
        if (a.solved && (!best.solved || a.inliers > best.inliers)) {
          best = a;
          frame.keyframe = idx;
        } else if (!best.solved && !a.solved) {
          last_failure = a.failure;
          if (a.matches > best.matches) best.matches = a.matches;
        }
      }
      if (!best.solved) best.failure = last_failure.empty() ? "render" : last_failure;
    }

    frame.solved = best.solved;
    frame.matches = best.matches;
    frame.inliers = best.inliers;
    if (best.solved) {
      frame.T_world_imu = best.T_map_cam * T_cam_imu;
      frame.err_cm = 100.0 * (frame.T_world_imu.p() - T_world_imu_gt->p()).norm();
      frame.err_deg = AngleDeg(frame.T_world_imu.q(), T_world_imu_gt->q());
      if (best.inliers < o.min_inliers) {
        frame.failure = "inliers";
      } else if (frame.err_cm > o.max_error_cm || frame.err_deg > o.max_error_deg) {
        frame.failure = "error";
      } else {
        frame.success = true;
      }
    } else {
      frame.failure = best.failure;
    }
    frame.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!scored.empty()) frame_ms.push_back(frame.ms);
    ++result.evaluated;
    if (frame.solved) ++result.solved;
    if (frame.success) {
      ++result.succeeded;
    } else if (frame.failure == "inliers") {
      ++result.fail_inliers;
    } else if (frame.failure == "error") {
      ++result.fail_error;
    } else {
      ++result.fail_no_solution;
    }
    result.frames.push_back(frame);
  }
  if (result.evaluated == 0) {
    return InvalidArgumentError(o.dataset_dir + ": no image has both a VIO pose (" +
                                o.vio_trajectory_path + ") and ground truth");
  }
  result.failure_rate = static_cast<double>(result.evaluated - result.succeeded) / result.evaluated;
  std::sort(frame_ms.begin(), frame_ms.end());
  const size_t n = frame_ms.size();
  if (n > 0)
    result.median_ms = n % 2 ? frame_ms[n / 2] : 0.5 * (frame_ms[n / 2 - 1] + frame_ms[n / 2]);
  return result;
}

}  // namespace nerfvins::bench
