#include "server/estimator/map/map_worker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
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

Status MapWorkerOptions::Validate(const std::string& p) const {
  NV_RETURN_IF_ERROR(
      CheckRange(baseline_m >= 0 && baseline_m <= 10, p + ".baseline_m", "in [0, 10]", baseline_m));
  NV_RETURN_IF_ERROR(CheckRange(render_scale > 0 && render_scale <= 1, p + ".render_scale",
                                "in (0, 1]", render_scale));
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
  NV_RETURN_IF_ERROR(matcher.Validate(p + ".matcher"));
  NV_RETURN_IF_ERROR(epipolar.Validate(p + ".epipolar"));
  NV_RETURN_IF_ERROR(ransac.Validate(p + ".ransac"));
  NV_RETURN_IF_ERROR(CheckRange(min_inliers >= 1, p + ".min_inliers", ">= 1", min_inliers));
  return Status::Ok();
}

Status ReadMapWorkerOptions(YamlReader* r, MapWorkerOptions* o) {
  NV_RETURN_IF_ERROR(r->Get("baseline_m", &o->baseline_m));
  NV_RETURN_IF_ERROR(r->Get("render_scale", &o->render_scale));
  NV_RETURN_IF_ERROR(r->Get("upsampler", &o->upsampler));
  NV_RETURN_IF_ERROR(r->Get("fsrcnn_model", &o->fsrcnn_model));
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
  return Status::Ok();
}

// ---------------------------------------------------------------------------

struct MapWorker::SuperRes {
  cv::dnn_superres::DnnSuperResImpl impl;
};

MapWorker::MapWorker(const MapWorkerOptions& options, std::unique_ptr<Renderer> renderer,
                     std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
                     const CameraCalibration& calibration)
    : options_(options),
      renderer_(std::move(renderer)),
      descriptor_(std::move(descriptor)),
      T_map_world_(T_map_world),
      T_world_map_(T_map_world.inverse()),
      calib_(calibration) {}

Result<std::unique_ptr<MapWorker>> MapWorker::Create(
    const MapWorkerOptions& options, std::unique_ptr<Renderer> renderer,
    std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
    const CameraCalibration& calibration, bool threaded) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (!renderer) return InvalidArgumentError("map worker: no renderer");
  if (!descriptor) return InvalidArgumentError("map worker: no descriptor");
  if (!(T_map_world.scale() > 0) || !std::isfinite(T_map_world.scale()) ||
      !T_map_world.p().allFinite() || !T_map_world.q().coeffs().allFinite()) {
    return InvalidArgumentError("map worker: T_map_world must be finite with scale > 0");
  }
  if (calibration.camera.width() <= 0) return InvalidArgumentError("map worker: no camera");
  std::unique_ptr<MapWorker> w(
      new MapWorker(options, std::move(renderer), std::move(descriptor), T_map_world, calibration));
  NV_RETURN_IF_ERROR(w->Init(threaded));
  return w;
}

Status MapWorker::Init(bool threaded) {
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
  if (threaded) worker_ = std::thread([this] { WorkerLoop(); });
  return Status::Ok();
}

MapWorker::~MapWorker() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

std::string MapWorker::renderer_name() const { return renderer_->name(); }
std::string MapWorker::descriptor_name() const { return descriptor_->name(); }

MapWorkerStats MapWorker::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

void MapWorker::PushResult(MapJobResult result) {
  done_.push_back(std::move(result));
  // Bounded: results older than the window are useless; keep the newest.
  while (done_.size() > 4) {
    done_.pop_front();
    ++stats_.evicted;
  }
}

void MapWorker::Submit(MapJob job) {
  if (!worker_.joinable()) {
    MapJobResult r = Run(std::move(job));
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.submitted;
    PushResult(std::move(r));
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.submitted;
    if (pending_) ++stats_.dropped;  // latest wins
    pending_ = std::make_unique<MapJob>(std::move(job));
  }
  cv_.notify_all();
}

std::vector<MapJobResult> MapWorker::TakeResults() {
  std::vector<MapJobResult> out;
  std::lock_guard<std::mutex> lock(mu_);
  out.reserve(done_.size());
  for (MapJobResult& r : done_) out.push_back(std::move(r));
  done_.clear();
  return out;
}

std::vector<MapJobResult> MapWorker::Drain() {
  std::unique_lock<std::mutex> lock(mu_);
  if (pending_) {
    pending_.reset();
    ++stats_.dropped;
  }
  cv_.wait(lock, [&] { return !busy_; });
  std::vector<MapJobResult> out;
  out.reserve(done_.size());
  for (MapJobResult& r : done_) out.push_back(std::move(r));
  done_.clear();
  return out;
}

void MapWorker::WorkerLoop() {
  for (;;) {
    std::unique_ptr<MapJob> job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stop_ || pending_; });
      if (stop_) return;
      job = std::move(pending_);
      busy_ = true;
    }
    MapJobResult result = Run(std::move(*job));
    {
      std::lock_guard<std::mutex> lock(mu_);
      busy_ = false;
      PushResult(std::move(result));
    }
    cv_.notify_all();
  }
}

MapJobResult MapWorker::Run(MapJob job) {
  const auto t_job = Clock::now();
  MapJobResult out;
  out.tracks_at_clone = std::move(job.tracks_at_clone);
  MapJobReport& rep = out.report;
  rep.clone_t_ns = job.clone_t_ns;
  out.observations.clone_t_ns = job.clone_t_ns;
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
      return out;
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
        descriptor_->DetectAndDescribe(job.grey, cv::Mat(), options_.max_features);
    if (!f_live.ok()) {
      rep.message = "describe (live) failed: " + f_live.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return out;
    }
    Result<FeatureSet> f_rend =
        descriptor_->DetectAndDescribe(rendered_gray, mask, options_.max_features);
    if (!f_rend.ok()) {
      rep.message = "describe (rendered) failed: " + f_rend.status().ToString();
      rep.timings.total_ms = MsSince(t_job);
      return out;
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
      return out;
    }
    rep.matches = static_cast<int>(matches->size());
    std::vector<Vec2> uv_live, uv_rend;
    uv_live.reserve(matches->size());
    uv_rend.reserve(matches->size());
    // Detection scale of a keypoint: its size over the smallest positive
    // size among its image's keypoints (MapMatch::live_scale).
    const auto min_size = [](const std::vector<cv::KeyPoint>& kps) {
      float m = std::numeric_limits<float>::infinity();
      for (const cv::KeyPoint& k : kps)
        if (k.size > 0 && k.size < m) m = k.size;
      return m;
    };
    const float min_live = min_size(f_live->keypoints), min_rend = min_size(f_rend->keypoints);
    const auto rel = [](float size, float smallest) {
      return size > 0 && std::isfinite(smallest) ? static_cast<double>(size / smallest) : 1.0;
    };
    std::vector<Vec2> scales;  // (live, rendered) per match
    for (const DescriptorMatch& m : *matches) {
      const cv::KeyPoint& a = f_live->keypoints[m.query];
      const cv::KeyPoint& b = f_rend->keypoints[m.train];
      uv_live.emplace_back(a.pt.x, a.pt.y);
      uv_rend.emplace_back(b.pt.x, b.pt.y);
      scales.emplace_back(rel(a.size, min_live), rel(b.size, min_rend));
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
      rep.skipped = true;
      rep.message = "too few inliers (" + std::to_string(n_in) + " < " +
                    std::to_string(options_.min_inliers) + ")";
      rep.timings.total_ms = MsSince(t_job);
      return out;
    }

    // 5. The observations: the inlier pairs (undistorted; a pair that cannot
    // be is left out) with the rendered depth. The rendered depth is in map
    // metres; the world's differ by the scale s.
    MapObservations& obs = out.observations;
    obs.T_world_rendered = T_world_rendered;
    obs.rendered_camera = cam_rendered;
    obs.matches.reserve(n_in);
    for (size_t i = 0; i < uv_live.size(); ++i) {
      if (!inlier[i]) continue;
      MapMatch m;
      m.uv_live = uv_live[i];
      m.uv_rendered = uv_rend[i];
      m.live_scale = scales[i].x();
      m.rendered_scale = scales[i].y();
      if (!calib_.camera.UndistortToNormalized(uv_live[i], &m.xy_live)) continue;
      if (!cam_rendered.UndistortToNormalized(uv_rend[i], &m.z_rendered)) continue;
      double depth = 0.0;
      if (SampleDepth(view->depth, uv_rend[i].x(), uv_rend[i].y(), sx, sy, &depth))
        m.depth_m = depth / T_map_world_.scale();
      obs.matches.push_back(m);
    }
  } catch (const std::exception& e) {
    rep.ok = false;
    rep.skipped = false;
    rep.message = std::string("map job failed: ") + e.what();
    out.observations.matches.clear();
  }
  rep.timings.total_ms = MsSince(t_job);
  return out;
}

}  // namespace nerfvins::estimator
