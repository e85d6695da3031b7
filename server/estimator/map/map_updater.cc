#include "server/estimator/map/map_updater.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/dnn_superres.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::estimator {

namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

cv::Mat ToGray(const cv::Mat& image) {
  if (image.channels() == 1) return image;
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_RGB2GRAY);
  return gray;
}

Status CheckRange(bool ok, const std::string& key, const std::string& rule, double value) {
  if (ok) return Status::Ok();
  return InvalidArgumentError(key + " must be " + rule + ", got " + std::to_string(value));
}

// Nearest-pixel depth lookup at a pixel of an image `scale_x/scale_y` times
// larger than the depth map; rejects invalid depths and depth edges (a 3x3
// neighbourhood whose depths differ by more than 5%).
bool SampleDepth(const cv::Mat& depth, double u_up, double v_up, double sx, double sy,
                 double* d_out) {
  if (depth.empty()) return false;
  const int u = static_cast<int>(std::lround((u_up + 0.5) / sx - 0.5));
  const int v = static_cast<int>(std::lround((v_up + 0.5) / sy - 0.5));
  if (u < 1 || v < 1 || u >= depth.cols - 1 || v >= depth.rows - 1) return false;
  float lo = std::numeric_limits<float>::infinity(), hi = 0.0f;
  for (int dv = -1; dv <= 1; ++dv) {
    const float* row = depth.ptr<float>(v + dv);
    for (int du = -1; du <= 1; ++du) {
      const float d = row[u + du];
      if (!(d > 0.0f) || !std::isfinite(d)) return false;
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  }
  if (hi - lo > 0.05f * lo) return false;
  *d_out = depth.at<float>(v, u);
  return true;
}

}  // namespace

const char* MapUpdateModeName(MapUpdateMode m) {
  return m == MapUpdateMode::kBearingDepth ? "bearing_depth" : "bearing";
}

Status MapUpdaterOptions::Validate(const std::string& p) const {
  NV_RETURN_IF_ERROR(
      CheckRange(baseline_m >= 0 && baseline_m <= 10, p + ".baseline_m", "in [0, 10]", baseline_m));
  NV_RETURN_IF_ERROR(CheckRange(render_scale > 0 && render_scale <= 1, p + ".render_scale",
                                "in (0, 1]", render_scale));
  NV_RETURN_IF_ERROR(
      CheckRange(every_n_frames >= 1, p + ".every_n_frames", ">= 1", every_n_frames));
  if (upsampler != "bicubic" && upsampler != "fsrcnn" && upsampler != "none") {
    return InvalidArgumentError(p + ".upsampler must be one of bicubic|fsrcnn|none, got '" +
                                upsampler + "'");
  }
  if (upsampler == "fsrcnn") {
    if (fsrcnn_model.empty())
      return InvalidArgumentError(p + ".fsrcnn_model is required with upsampler fsrcnn");
    const double k = 1.0 / render_scale;
    if (std::abs(k - std::round(k)) > 1e-6 || std::round(k) < 2 || std::round(k) > 4) {
      return InvalidArgumentError(
          p + ".render_scale must be 1/2, 1/3 or 1/4 with upsampler fsrcnn, got " +
          std::to_string(render_scale));
    }
  }
  if (descriptor.empty())
    return InvalidArgumentError(p + ".descriptor must name a descriptor plugin");
  NV_RETURN_IF_ERROR(matcher.Validate(p + ".matcher"));
  NV_RETURN_IF_ERROR(epipolar.Validate(p + ".epipolar"));
  NV_RETURN_IF_ERROR(ransac.Validate(p + ".ransac"));
  NV_RETURN_IF_ERROR(CheckRange(min_inliers >= 1, p + ".min_inliers", ">= 1", min_inliers));
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_px > 0 && std::isfinite(sigma_px), p + ".sigma_px", "> 0", sigma_px));
  NV_RETURN_IF_ERROR(CheckRange(sigma_align_rot_deg >= 0, p + ".sigma_align_rot_deg", ">= 0",
                                sigma_align_rot_deg));
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_align_pos_m >= 0, p + ".sigma_align_pos_m", ">= 0", sigma_align_pos_m));
  NV_RETURN_IF_ERROR(
      CheckRange(nominal_depth_m > 0, p + ".nominal_depth_m", "> 0", nominal_depth_m));
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_depth_rel > 0, p + ".sigma_depth_rel", "> 0", sigma_depth_rel));
  NV_RETURN_IF_ERROR(CheckRange(track_association_px > 0, p + ".track_association_px", "> 0",
                                track_association_px));
  return Status::Ok();
}

Status LoadMapUpdaterOptions(YamlReader* r, MapUpdaterOptions* o) {
  NV_RETURN_IF_ERROR(r->Get("baseline_m", &o->baseline_m));
  NV_RETURN_IF_ERROR(r->Get("render_scale", &o->render_scale));
  NV_RETURN_IF_ERROR(r->Get("every_n_frames", &o->every_n_frames));
  NV_RETURN_IF_ERROR(r->Get("upsampler", &o->upsampler));
  NV_RETURN_IF_ERROR(r->Get("fsrcnn_model", &o->fsrcnn_model));
  NV_RETURN_IF_ERROR(r->Get("descriptor", &o->descriptor));
  if (r->Has("descriptor_config")) {
    const YAML::Node dc = r->Raw("descriptor_config");
    if (dc.IsScalar()) {
      o->descriptor_config = dc.as<std::string>();
    } else if (dc.IsMap()) {
      YAML::Emitter em;
      em << dc;
      o->descriptor_config = em.c_str();
    } else if (!dc.IsNull()) {
      return InvalidArgumentError(r->KeyPath("descriptor_config") +
                                  " must be a mapping or a YAML string");
    }
  }
  NV_RETURN_IF_ERROR(r->Get("max_features", &o->max_features));
  YamlReader m;
  NV_RETURN_IF_ERROR(r->Child("matcher", &m));
  NV_RETURN_IF_ERROR(m.Get("ratio", &o->matcher.ratio));
  NV_RETURN_IF_ERROR(m.Get("mutual_check", &o->matcher.mutual_check));
  NV_RETURN_IF_ERROR(m.Get("max_distance", &o->matcher.max_distance));
  NV_RETURN_IF_ERROR(m.Get("threads", &o->matcher.threads));
  NV_RETURN_IF_ERROR(m.Finish());
  YamlReader e;
  NV_RETURN_IF_ERROR(r->Child("epipolar", &e));
  NV_RETURN_IF_ERROR(e.Get("max_error_px", &o->epipolar.max_error_px));
  NV_RETURN_IF_ERROR(e.Get("min_baseline", &o->epipolar.min_baseline));
  NV_RETURN_IF_ERROR(e.Finish());
  NV_RETURN_IF_ERROR(r->Get("ransac_fallback", &o->ransac_fallback));
  YamlReader rs;
  NV_RETURN_IF_ERROR(r->Child("ransac", &rs));
  NV_RETURN_IF_ERROR(rs.Get("threshold_px", &o->ransac.threshold_px));
  NV_RETURN_IF_ERROR(rs.Get("confidence", &o->ransac.confidence));
  NV_RETURN_IF_ERROR(rs.Get("max_iterations", &o->ransac.max_iterations));
  NV_RETURN_IF_ERROR(rs.Get("min_matches", &o->ransac.min_matches));
  NV_RETURN_IF_ERROR(rs.Finish());
  NV_RETURN_IF_ERROR(r->Get("min_inliers", &o->min_inliers));
  NV_RETURN_IF_ERROR(r->Get("sigma_px", &o->sigma_px));
  NV_RETURN_IF_ERROR(r->Get("sigma_align_rot_deg", &o->sigma_align_rot_deg));
  NV_RETURN_IF_ERROR(r->Get("sigma_align_pos_m", &o->sigma_align_pos_m));
  NV_RETURN_IF_ERROR(r->Get("nominal_depth_m", &o->nominal_depth_m));
  std::string mode = MapUpdateModeName(o->mode);
  NV_RETURN_IF_ERROR(r->Get("mode", &mode));
  if (mode == "bearing") {
    o->mode = MapUpdateMode::kBearing;
  } else if (mode == "bearing_depth") {
    o->mode = MapUpdateMode::kBearingDepth;
  } else {
    return InvalidArgumentError(r->KeyPath("mode") + " must be bearing|bearing_depth, got '" +
                                mode + "'");
  }
  NV_RETURN_IF_ERROR(r->Get("sigma_depth_rel", &o->sigma_depth_rel));
  NV_RETURN_IF_ERROR(r->Get("track_association_px", &o->track_association_px));
  NV_RETURN_IF_ERROR(r->Get("synchronous", &o->synchronous));
  NV_RETURN_IF_ERROR(r->Finish());
  return o->Validate(r->path());
}

// ---------------------------------------------------------------------------

struct MapUpdater::Job {
  int64_t clone_t_ns = 0;
  cv::Mat live_gray;
  SE3d T_world_cam;
  std::vector<ActiveFeature> active;
};

struct MapUpdater::Result_ {
  MapJobReport report;
  std::vector<MapObservation> bearings;
  std::vector<MapPointObservation> points;
};

struct MapUpdater::SuperRes {
  cv::dnn_superres::DnnSuperResImpl impl;
};

MapUpdater::MapUpdater(const MapUpdaterOptions& options, std::unique_ptr<Renderer> renderer,
                       std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
                       const CameraCalibration& calibration)
    : options_(options),
      renderer_(std::move(renderer)),
      descriptor_(std::move(descriptor)),
      T_map_world_(T_map_world),
      T_world_map_(T_map_world.inverse()),
      calib_(calibration) {}

Result<std::unique_ptr<MapUpdater>> MapUpdater::Create(
    const MapUpdaterOptions& options, std::unique_ptr<Renderer> renderer,
    std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
    const CameraCalibration& calibration) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (!renderer) return InvalidArgumentError("map updater: no renderer");
  if (!descriptor) return InvalidArgumentError("map updater: no descriptor");
  if (!(T_map_world.scale() > 0) || !std::isfinite(T_map_world.scale()) ||
      !T_map_world.p().allFinite() || !T_map_world.q().coeffs().allFinite()) {
    return InvalidArgumentError("map updater: T_map_world must be finite with scale > 0");
  }
  if (calibration.camera.width() <= 0) return InvalidArgumentError("map updater: no camera");
  std::unique_ptr<MapUpdater> u(new MapUpdater(options, std::move(renderer), std::move(descriptor),
                                               T_map_world, calibration));
  NV_RETURN_IF_ERROR(u->Init());
  return u;
}

Status MapUpdater::Init() {
  render_camera_ = calib_.camera.Scaled(options_.render_scale);
  if (render_camera_.width() < 8 || render_camera_.height() < 8) {
    return InvalidArgumentError("map.render_scale " + std::to_string(options_.render_scale) +
                                " gives a render image of " +
                                std::to_string(render_camera_.width()) + "x" +
                                std::to_string(render_camera_.height()) + " px (too small)");
  }
  if (options_.upsampler == "fsrcnn") {
    superres_ = std::make_unique<SuperRes>();
    try {
      superres_->impl.readModel(options_.fsrcnn_model);
      superres_->impl.setModel("fsrcnn",
                               static_cast<int>(std::lround(1.0 / options_.render_scale)));
    } catch (const cv::Exception& e) {
      return InvalidArgumentError("map.fsrcnn_model '" + options_.fsrcnn_model +
                                  "' could not be loaded: " + e.what());
    }
  }
  if (!options_.synchronous) worker_ = std::thread([this] { WorkerLoop(); });
  return Status::Ok();
}

MapUpdater::~MapUpdater() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::string MapUpdater::renderer_name() const { return renderer_->name(); }
std::string MapUpdater::descriptor_name() const { return descriptor_->name(); }

MapUpdaterStats MapUpdater::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void MapUpdater::WorkerLoop() {
  for (;;) {
    std::unique_ptr<Job> job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_ || pending_; });
      if (stop_) return;
      job = std::move(pending_);
      busy_ = true;
    }
    auto result = std::make_unique<Result_>();
    RunJob(*job, result.get());
    {
      std::lock_guard<std::mutex> lock(mu_);
      busy_ = false;
      done_.push_back(std::move(result));
      // Bounded: results older than the window are useless; keep the newest.
      while (done_.size() > 4) {
        done_.pop_front();
        ++stats_.stale;
      }
    }
    cv_.notify_all();
  }
}

void MapUpdater::RunJob(const Job& job, Result_* out) {
  const auto t_job = Clock::now();
  MapJobReport& rep = out->report;
  rep.clone_t_ns = job.clone_t_ns;
  try {
    // 1. Render beside the camera.
    const SE3d T_world_render =
        job.T_world_cam * SE3d::Translation(Vec3(options_.baseline_m, 0, 0));
    const SE3d T_map_render = T_map_world_ * T_world_render;
    auto t0 = Clock::now();
    Result<RenderedView> view = renderer_->Render(T_map_render, render_camera_);
    rep.timings.render_ms = MsSince(t0);
    if (!view.ok()) {
      rep.message = "render failed: " + view.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return;
    }
    const SE3d T_world_rendered = T_world_map_ * view->T_map_rendered;

    // 2. Upsample to the live resolution (the descriptor sees comparable scales).
    t0 = Clock::now();
    cv::Mat rendered_gray = ToGray(view->rgb);
    Camera cam_rendered = view->camera;
    const int W = calib_.camera.width(), H = calib_.camera.height();
    if (options_.upsampler != "none" && (rendered_gray.cols != W || rendered_gray.rows != H)) {
      cv::Mat up;
      if (superres_) {
        cv::Mat bgr, sr;
        cv::cvtColor(rendered_gray, bgr, cv::COLOR_GRAY2BGR);
        superres_->impl.upsample(bgr, sr);
        cv::cvtColor(sr, up, cv::COLOR_BGR2GRAY);
        if (up.cols != W || up.rows != H) cv::resize(up, up, cv::Size(W, H), 0, 0, cv::INTER_CUBIC);
      } else {
        cv::resize(rendered_gray, up, cv::Size(W, H), 0, 0, cv::INTER_CUBIC);
      }
      cam_rendered = view->camera.Resized(W, H);
      rendered_gray = up;
    }
    const double sx = static_cast<double>(cam_rendered.width()) / view->camera.width();
    const double sy = static_cast<double>(cam_rendered.height()) / view->camera.height();
    cv::Mat mask;
    if (!view->depth.empty()) {
      cv::Mat valid = view->depth > 0.0f;
      cv::resize(valid, mask, rendered_gray.size(), 0, 0, cv::INTER_NEAREST);
    }
    rep.timings.upsample_ms = MsSince(t0);

    // 3. Describe both images.
    t0 = Clock::now();
    Result<FeatureSet> f_live =
        descriptor_->DetectAndDescribe(job.live_gray, cv::Mat(), options_.max_features);
    if (!f_live.ok()) {
      rep.message = "describe (live) failed: " + f_live.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return;
    }
    Result<FeatureSet> f_rend =
        descriptor_->DetectAndDescribe(rendered_gray, mask, options_.max_features);
    if (!f_rend.ok()) {
      rep.message = "describe (rendered) failed: " + f_rend.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return;
    }
    rep.timings.describe_ms = MsSince(t0);
    rep.live_features = static_cast<int>(f_live->keypoints.size());
    rep.rendered_features = static_cast<int>(f_rend->keypoints.size());

    // 4. Match and verify against the known relative pose.
    t0 = Clock::now();
    Result<std::vector<DescriptorMatch>> matches =
        MatchFeatures(*f_live, *f_rend, options_.matcher);
    if (!matches.ok()) {
      rep.message = "match failed: " + matches.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return;
    }
    rep.matches = static_cast<int>(matches->size());
    std::vector<Vec2> uv_live, uv_rend;
    uv_live.reserve(matches->size());
    uv_rend.reserve(matches->size());
    for (const DescriptorMatch& m : *matches) {
      const cv::Point2f& a = f_live->keypoints[m.query].pt;
      const cv::Point2f& b = f_rend->keypoints[m.train].pt;
      uv_live.emplace_back(a.x, a.y);
      uv_rend.emplace_back(b.x, b.y);
    }
    std::vector<uint8_t> inlier(uv_live.size(), 0);
    int n_in = 0;
    if (!uv_live.empty()) {
      const SE3d T_cam_rendered = job.T_world_cam.inverse() * T_world_rendered;
      Result<GeometricCheckResult> g = CheckEpipolarKnownPose(
          uv_live, calib_.camera, uv_rend, cam_rendered, T_cam_rendered, options_.epipolar);
      if (g.ok()) {
        inlier = g->inliers;
        n_in = static_cast<int>(std::count(inlier.begin(), inlier.end(), 1));
      }
      if (n_in < options_.min_inliers && options_.ransac_fallback &&
          static_cast<int>(uv_live.size()) >= options_.ransac.min_matches) {
        Result<GeometricCheckResult> gr =
            CheckFundamentalRansac(uv_live, calib_.camera, uv_rend, cam_rendered, options_.ransac);
        if (gr.ok()) {
          const int n_r = static_cast<int>(std::count(gr->inliers.begin(), gr->inliers.end(), 1));
          if (n_r > n_in) {
            inlier = gr->inliers;
            n_in = n_r;
            rep.used_ransac = true;
          }
        }
      }
    }
    rep.inliers = n_in;
    rep.timings.match_ms = MsSince(t0);
    rep.ok = true;
    if (n_in < options_.min_inliers) {
      rep.message = "too few inliers (" + std::to_string(n_in) + " < " +
                    std::to_string(options_.min_inliers) + ")";
      rep.timings.total_ms = MsSince(t_job);
      return;
    }

    // 5. Measurements.
    const Mat3 R_rendered_world = T_world_rendered.R().transpose();
    const double sigma_rot = options_.sigma_align_rot_deg * M_PI / 180.0;
    const double sigma_pos = options_.sigma_align_pos_m;
    const double f_rend_px = 0.5 * (cam_rendered.fx() + cam_rendered.fy());
    const double f_live_px = 0.5 * (calib_.camera.fx() + calib_.camera.fy());
    const double r2 = options_.track_association_px * options_.track_association_px;
    for (size_t i = 0; i < uv_live.size(); ++i) {
      if (!inlier[i]) continue;
      Vec2 xy_live, z;
      if (!calib_.camera.UndistortToNormalized(uv_live[i], &xy_live)) continue;
      if (!cam_rendered.UndistortToNormalized(uv_rend[i], &z)) continue;
      double depth = 0.0;
      const bool has_depth =
          SampleDepth(view->depth, uv_rend[i].x(), uv_rend[i].y(), sx, sy, &depth);
      // The rendered depth is in map metres; the bearing geometry in world
      // metres differs by the scale s.
      const double d_world = has_depth ? depth / T_map_world_.scale() : options_.nominal_depth_m;
      const Vec3 p_r = d_world * Vec3(z.x(), z.y(), 1.0);
      Eigen::Matrix<double, 2, 3> dpi;
      dpi << 1.0 / p_r.z(), 0.0, -p_r.x() / (p_r.z() * p_r.z()), 0.0, 1.0 / p_r.z(),
          -p_r.y() / (p_r.z() * p_r.z());
      Mat2 cov = Mat2::Identity() * std::pow(options_.sigma_px / f_rend_px, 2);
      if (sigma_rot > 0) {
        const Eigen::Matrix<double, 2, 3> J_R = dpi * Skew(p_r);
        cov += sigma_rot * sigma_rot * J_R * J_R.transpose();
      }
      if (sigma_pos > 0) {
        const Eigen::Matrix<double, 2, 3> J_p = dpi * R_rendered_world;
        cov += sigma_pos * sigma_pos * J_p * J_p.transpose();
      }

      if (options_.mode == MapUpdateMode::kBearingDepth && has_depth) {
        MapPointObservation po;
        po.p_world = T_world_rendered * p_r;
        // Depth noise along the ray plus the alignment position noise.
        const Vec3 ray = p_r.normalized();
        const double sd = options_.sigma_depth_rel * d_world;
        const Mat3 R_wr = T_world_rendered.R();
        po.cov_p_world = R_wr * (sd * sd * ray * ray.transpose()) * R_wr.transpose() +
                         Mat3::Identity() * (sigma_pos * sigma_pos + 1e-8) +
                         Mat3::Identity() * std::pow(sigma_rot * d_world, 2) +
                         Mat3::Identity() * std::pow(options_.sigma_px / f_rend_px * d_world, 2);
        po.live_xy = xy_live;
        po.cov_xy = Mat2::Identity() * std::pow(options_.sigma_px / f_live_px, 2);
        out->points.push_back(po);
        continue;
      }

      MapObservation o;
      o.view.T_world_cam = T_world_rendered;
      o.view.z = z;
      o.view.cov = cov;
      o.live_xy = xy_live;
      o.has_live_xy = true;
      // The KLT track of the live keypoint, if one is close enough.
      double best = r2;
      for (const ActiveFeature& a : job.active) {
        const double d2 = (a.uv - uv_live[i]).squaredNorm();
        if (d2 <= best) {
          best = d2;
          o.feature_id = a.id;
        }
      }
      out->bearings.push_back(o);
    }
  } catch (const std::exception& e) {
    rep.ok = false;
    rep.message = std::string("map job failed: ") + e.what();
  }
  rep.timings.total_ms = MsSince(t_job);
}

void MapUpdater::Apply(Estimator* est, Result_* r, std::vector<MapJobReport>* reports) {
  MapJobReport& rep = r->report;
  std::lock_guard<std::mutex> lock(mu_);  // stats
  ++stats_.completed;
  if (!rep.ok) {
    ++stats_.failed;
  } else if (rep.inliers < options_.min_inliers) {
    ++stats_.skipped;
  } else if (!est->CloneCameraPose(rep.clone_t_ns).ok()) {
    ++stats_.stale;
    rep.message = "clone left the window before the result arrived";
  } else {
    const auto t0 = Clock::now();
    bool any = false;
    if (!r->bearings.empty()) {
      Result<MapUpdateReport> u = est->ApplyMapObservations(rep.clone_t_ns, r->bearings);
      if (u.ok()) {
        rep.update = *u;
        any = true;
      } else {
        rep.message = "filter rejected the map update: " + u.status().ToString();
      }
    }
    if (!r->points.empty()) {
      Result<MapUpdateReport> u = est->ApplyMapPointObservations(rep.clone_t_ns, r->points);
      if (u.ok()) {
        rep.depth_update = *u;
        any = true;
      } else {
        rep.message = "filter rejected the 2D-3D update: " + u.status().ToString();
      }
    }
    rep.update_ms = MsSince(t0);
    if (any) {
      rep.applied = true;
      ++stats_.applied;
      stats_.matches += rep.matches;
      stats_.inliers += rep.inliers;
    }
  }
  reports->push_back(rep);
}

Result<std::vector<MapJobReport>> MapUpdater::OnFrame(Estimator* est, int64_t t_ns,
                                                      const cv::Mat& image) {
  if (!est) return InvalidArgumentError("map updater: no estimator");
  std::vector<MapJobReport> reports;
  const bool due = (frame_counter_++ % options_.every_n_frames) == 0;
  // Apply what the worker finished, on the images that submit the next job
  // (every image when every_n_frames is 1): the map work of the estimator
  // thread is batched onto one image in every_n_frames and the others run at
  // the VIO-only cost. A result waits at most every_n_frames - 1 images; its
  // clone is still in the window unless that exceeds it (then it is stale).
  if (due) {
    std::deque<std::unique_ptr<Result_>> done;
    {
      std::lock_guard<std::mutex> lock(mu_);
      done.swap(done_);
    }
    for (auto& r : done) Apply(est, r.get(), &reports);
  }
  if (!due || !est->initialized() || est->tracking_state() != TrackingState::kTracking)
    return reports;
  Result<SE3d> T_world_cam = est->CloneCameraPose(t_ns);
  if (!T_world_cam.ok()) return reports;  // e.g. a ZUPT image is not cloned

  auto job = std::make_unique<Job>();
  job->clone_t_ns = t_ns;
  job->T_world_cam = *T_world_cam;
  job->live_gray = ToGray(image).clone();
  if (Tracker* tr = est->tracker()) job->active = tr->ActiveFeatures();

  if (options_.synchronous) {
    Result_ r;
    RunJob(*job, &r);
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++stats_.submitted;
    }
    Apply(est, &r, &reports);
    return reports;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.submitted;
    if (pending_) ++stats_.dropped;  // latest wins
    pending_ = std::move(job);
  }
  cv_.notify_all();
  return reports;
}

Result<std::vector<MapJobReport>> MapUpdater::Flush(Estimator* est) {
  std::vector<MapJobReport> reports;
  std::deque<std::unique_ptr<Result_>> done;
  {
    std::unique_lock<std::mutex> lock(mu_);
    if (pending_) {
      pending_.reset();
      ++stats_.dropped;
    }
    cv_.wait(lock, [&] { return !busy_; });
    done.swap(done_);
  }
  for (auto& r : done) Apply(est, r.get(), &reports);
  return reports;
}

}  // namespace nerfvins::estimator
