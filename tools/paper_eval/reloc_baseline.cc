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

/// What every frame of the baseline uses: the inputs, the plugins and the constants.
struct Context {
  Context(const RelocOptions& options, const CameraCalibration& calibration,
          const map::TransformsJson& keyframes, PluginRenderer& renderer_plugin,
          PluginDescriptorExtractor& descriptor_plugin)
      : o(options),
        calib(calibration),
        kf(keyframes),
        renderer(renderer_plugin),
        descriptor(descriptor_plugin),
        T_cam_imu(calibration.T_imu_cam.inverse()),
        cos_max(std::cos(options.max_angle_deg * M_PI / 180.0)),
        K(cv::Mat::eye(3, 3, CV_64F)),
        reproj(options.ransac_reproj_px / calibration.camera.fx()) {
    mopts.ratio = options.ratio;
    mopts.mutual_check = true;
  }

  const RelocOptions& o;
  const CameraCalibration& calib;
  const map::TransformsJson& kf;
  PluginRenderer& renderer;
  PluginDescriptorExtractor& descriptor;
  MatcherOptions mopts;
  const SE3d T_cam_imu;
  const double cos_max;  ///< cos(max_angle_deg)
  const cv::Mat K;       ///< identity: PnP in normalized coordinates
  const double reproj;   ///< RANSAC threshold in normalized units
};

/// Steps 1-2: the k_nearest keyframes (score, index), best first, whose
/// optical axis is within max_angle_deg of the prior's.
std::vector<std::pair<double, int>> NearestKeyframes(const Context& c,
                                                     const SE3d& T_map_cam_prior) {
  const Vec3 z_prior = T_map_cam_prior.R().col(2);
  std::vector<std::pair<double, int>> scored;
  for (size_t i = 0; i < c.kf.frames.size(); ++i) {
    const SE3d& T = c.kf.frames[i].T_map_cam;
    const double cos_angle = std::clamp(T.R().col(2).dot(z_prior), -1.0, 1.0);
    if (cos_angle < c.cos_max) continue;
    scored.emplace_back((T.p() - T_map_cam_prior.p()).norm() + std::acos(cos_angle),
                        static_cast<int>(i));
  }
  std::sort(scored.begin(), scored.end());
  if (scored.size() > static_cast<size_t>(c.o.k_nearest)) scored.resize(c.o.k_nearest);
  return scored;
}

/// Step 5: EPnP in RANSAC on the 2D-3D correspondences, refined with
/// Levenberg-Marquardt on the inliers. `a.matches` is the caller's.
Attempt SolvePnp(const Context& c, const std::vector<cv::Point3f>& object,
                 const std::vector<cv::Point2f>& image, int matches) {
  Attempt a;
  a.matches = matches;
  if (object.size() < 6) {
    a.failure = "matching";
    return a;
  }
  cv::Mat rvec, tvec;
  std::vector<int> inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object, image, c.K, cv::noArray(), rvec, tvec, false,
                            c.o.ransac_iterations, static_cast<float>(c.reproj), 0.999, inliers,
                            cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok || inliers.size() < 4) {
    a.failure = "pnp";
    return a;
  }
  // Refine on the inliers (Levenberg-Marquardt on the reprojection error).
  std::vector<cv::Point3f> oi;
  std::vector<cv::Point2f> ii;
  for (int i : inliers) {
    oi.push_back(object[i]);
    ii.push_back(image[i]);
  }
  try {
    cv::solvePnPRefineLM(oi, ii, c.K, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
  }
  cv::Mat Rcv;
  cv::Rodrigues(rvec, Rcv);
  Mat3 R_cam_map;
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col) R_cam_map(r, col) = Rcv.at<double>(r, col);
  const Vec3 p_cam_map(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  if (!R_cam_map.allFinite() || !p_cam_map.allFinite()) {
    a.failure = "pnp";
    return a;
  }
  a.solved = true;
  a.inliers = static_cast<int>(inliers.size());
  a.T_map_cam = SE3d(R_cam_map, p_cam_map).inverse();
  return a;
}

/// Steps 3-5 for one keyframe: render it with depth, match the live image to
/// the render, back-project the matched rendered keypoints and solve PnP.
/// A render failure is an Attempt that failed; a renderer without depth or a
/// plugin error is an error.
Result<Attempt> TryKeyframe(const Context& c, const FeatureSet& live, int idx) {
  const map::MapFrame& key = c.kf.frames[idx];
  Result<RenderedView> view = c.renderer.Render(key.T_map_cam, c.kf.camera);
  if (!view.ok()) {
    Attempt a;
    a.failure = "render";
    return a;
  }
  if (view->depth.empty()) {
    return FailedPreconditionError("reloc: renderer '" + c.o.renderer +
                                   "' returned no depth (the baseline needs depth)");
  }
  Result<FeatureSet> rendered =
      c.descriptor.DetectAndDescribe(view->rgb, cv::Mat(), c.o.max_features);
  if (!rendered.ok())
    return rendered.status().WithContext("reloc: rendered keyframe " + std::to_string(idx));
  Result<std::vector<DescriptorMatch>> matches = MatchFeatures(live, *rendered, c.mopts);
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
    const cv::Point2f& ul = live.keypoints[m.query].pt;
    Vec2 xy;
    if (!c.calib.camera.UndistortToNormalized(Vec2(ul.x, ul.y), &xy)) continue;
    object.emplace_back(static_cast<float>(p_map.x()), static_cast<float>(p_map.y()),
                        static_cast<float>(p_map.z()));
    image.emplace_back(static_cast<float>(xy.x()), static_cast<float>(xy.y()));
  }
  return SolvePnp(c, object, image, static_cast<int>(matches->size()));
}

/// Steps 3-5 over the nearest keyframes: the solution with the most inliers
/// (its keyframe index in *keyframe), or the last failure and the most matches.
Result<Attempt> BestKeyframe(const Context& c, const ImageRecord& rec,
                             const std::vector<std::pair<double, int>>& scored, int* keyframe) {
  Attempt best;
  best.failure = scored.empty() ? "no keyframe" : "";
  if (scored.empty()) return best;
  const cv::Mat live = cv::imread(rec.path, cv::IMREAD_GRAYSCALE);
  if (live.empty()) return DataLossError(rec.path + ": cannot read the image");
  Result<FeatureSet> live_features =
      c.descriptor.DetectAndDescribe(live, cv::Mat(), c.o.max_features);
  if (!live_features.ok()) return live_features.status().WithContext(rec.path + ": live image");
  std::string last_failure;
  for (const auto& [score, idx] : scored) {
    (void)score;
    NV_ASSIGN_OR_RETURN(Attempt a, TryKeyframe(c, *live_features, idx));
    if (a.solved && (!best.solved || a.inliers > best.inliers)) {
      best = a;
      *keyframe = idx;
    } else if (!best.solved && !a.solved) {
      last_failure = a.failure;
      if (a.matches > best.matches) best.matches = a.matches;
    }
  }
  if (!best.solved) best.failure = last_failure.empty() ? "render" : last_failure;
  return best;
}

/// Step 6: the frame's pose, its error against the ground truth and its verdict.
void Judge(const Context& c, const Attempt& best, const SE3d& T_world_imu_gt, RelocFrame* frame) {
  frame->solved = best.solved;
  frame->matches = best.matches;
  frame->inliers = best.inliers;
  if (!best.solved) {
    frame->failure = best.failure;
    return;
  }
  frame->T_world_imu = best.T_map_cam * c.T_cam_imu;
  frame->err_cm = 100.0 * (frame->T_world_imu.p() - T_world_imu_gt.p()).norm();
  frame->err_deg = AngleDeg(frame->T_world_imu.q(), T_world_imu_gt.q());
  if (best.inliers < c.o.min_inliers) {
    frame->failure = "inliers";
  } else if (frame->err_cm > c.o.max_error_cm || frame->err_deg > c.o.max_error_deg) {
    frame->failure = "error";
  } else {
    frame->success = true;
  }
}

/// Counts the frame in the result's totals and keeps it.
void Tally(const RelocFrame& frame, RelocResult* result) {
  ++result->evaluated;
  if (frame.solved) ++result->solved;
  if (frame.success) {
    ++result->succeeded;
  } else if (frame.failure == "inliers") {
    ++result->fail_inliers;
  } else if (frame.failure == "error") {
    ++result->fail_error;
  } else {
    ++result->fail_no_solution;
  }
  result->frames.push_back(frame);
}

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

  const Context c(o, calib, kf, *renderer, *descriptor);
  const int64_t td_ns = static_cast<int64_t>(std::llround(calib.time_offset_s * 1e9));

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
    // The prior is the VIO pose (T_map_world = identity, see the header).
    const std::vector<std::pair<double, int>> scored =
        NearestKeyframes(c, *T_world_imu_vio * calib.T_imu_cam);
    NV_ASSIGN_OR_RETURN(Attempt best, BestKeyframe(c, rec, scored, &frame.keyframe));
    Judge(c, best, *T_world_imu_gt, &frame);
    frame.ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!scored.empty()) frame_ms.push_back(frame.ms);
    Tally(frame, &result);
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
