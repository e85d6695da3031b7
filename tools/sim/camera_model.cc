#include "tools/sim/camera_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace nerfvins::sim {
namespace {

double SrgbEncode(double l) {
  l = std::clamp(l, 0.0, 1.0);
  return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}
double SrgbEncodeSlope(double l) {
  l = std::clamp(l, 1e-9, 1.0);
  return l <= 0.0031308 ? 12.92 : 1.055 / 2.4 * std::pow(l, 1.0 / 2.4 - 1.0);
}
double SrgbDecode(double e) {
  e = std::clamp(e, 0.0, 1.0);
  return e <= 0.04045 ? e / 12.92 : std::pow((e + 0.055) / 1.055, 2.4);
}

constexpr double kLuma[3] = {0.299, 0.587, 0.114};

}  // namespace

// ---------------------------------------------------------------------------
// Exposure and auto-exposure
// ---------------------------------------------------------------------------

ExposureSetting SplitExposure(const ExposureOptions& o, double total_s) {
  const double t_min = o.min_exposure_ms * 1e-3, t_max = o.max_exposure_ms * 1e-3;
  const double E = std::clamp(total_s, t_min * o.min_gain, t_max * o.max_gain);
  ExposureSetting s;
  s.exposure_s = std::clamp(E / o.min_gain, t_min, t_max);
  s.gain = std::clamp(E / s.exposure_s, o.min_gain, o.max_gain);
  return s;
}

ExposureSetting AeStep(const ExposureOptions& o, bool srgb, const ExposureSetting& current,
                       const ExposureSetting& metered, double metered_mean) {
  const double gamma = srgb ? 2.2 : 1.0;
  // A black frame asks for the most exposure, a white one for a large cut.
  const double m = std::clamp(metered_mean, 1.0 / 255.0, 1.0);
  const double desired = metered.Total() * std::pow(o.target_mean / m, gamma);
  const double log_e = std::log(current.Total());
  const double next = std::exp(log_e + o.ae_rate * (std::log(desired) - log_e));
  return SplitExposure(o, next);
}

ExposureSchedule::ExposureSchedule(const ExposureOptions& options, bool srgb,
                                   const ExposureSetting& initial, double initial_near_depth_m)
    : options_(options), srgb_(srgb), initial_depth_(initial_near_depth_m) {
  settings_.push_back(options.auto_exposure ? initial : SplitExposure(options, initial.Total()));
  if (!options.auto_exposure) {
    ExposureSetting fixed;
    fixed.exposure_s = options.exposure_ms * 1e-3;
    fixed.gain = options.gain;
    settings_[0] = fixed;
  }
}

bool ExposureSchedule::Ready(int k) const {
  const int L = options_.ae_latency_frames;
  const int src = k - L;
  return src < 0 || (src < static_cast<int>(means_.size()) && !std::isnan(means_[src]));
}

bool ExposureSchedule::Wait(int k, ExposureSetting* setting, double* near_depth_m) {
  std::unique_lock<std::mutex> lock(mu_);
  const int L = options_.ae_latency_frames;
  for (;;) {
    if (aborted_) return false;
    // Extend the known settings in frame order as far as the statistics allow.
    while (static_cast<int>(settings_.size()) <= k && Ready(static_cast<int>(settings_.size()))) {
      const int j = static_cast<int>(settings_.size());
      const ExposureSetting& prev = settings_.back();
      const int src = j - L;
      if (!options_.auto_exposure || src < 0) {
        settings_.push_back(prev);
      } else {
        settings_.push_back(AeStep(options_, srgb_, prev, settings_[src], means_[src]));
      }
    }
    if (static_cast<int>(settings_.size()) > k) break;
    cv_.wait(lock);
  }
  *setting = settings_[k];
  const int src = k - L;
  *near_depth_m = src < 0 ? initial_depth_ : depths_[src];
  if (!(*near_depth_m > 0.0)) *near_depth_m = initial_depth_;
  return true;
}

void ExposureSchedule::Publish(int k, double mean, double near_depth_m) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (static_cast<int>(means_.size()) <= k) {
      means_.resize(k + 1, std::numeric_limits<double>::quiet_NaN());
      depths_.resize(k + 1, 0.0);
    }
    means_[k] = mean;
    depths_[k] = near_depth_m;
  }
  cv_.notify_all();
}

void ExposureSchedule::Abort() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    aborted_ = true;
  }
  cv_.notify_all();
}

// ---------------------------------------------------------------------------
// Sensor and image processing
// ---------------------------------------------------------------------------

SensorModel::SensorModel(const CameraRealismOptions& options, const Vec3& white_balance,
                         uint64_t prnu_seed, int width, int height)
    : options_(options), white_balance_(white_balance), width_(width), height_(height) {
  max_dn_ = std::ldexp(1.0, options.sensor.adc_bits) - 1.0;
  e_per_dn_ = options.sensor.full_well_e / max_dn_;
  vignetting_.create(height, width, CV_32FC1);
  const double cx = (width - 1) / 2.0, cy = (height - 1) / 2.0;
  const double r2_corner = cx * cx + cy * cy;
  for (int v = 0; v < height; ++v) {
    float* row = vignetting_.ptr<float>(v);
    for (int u = 0; u < width; ++u) {
      const double r2 = ((u - cx) * (u - cx) + (v - cy) * (v - cy)) / r2_corner;
      row[u] = static_cast<float>(1.0 - options.optics.vignetting * r2);
    }
  }
  prnu_.create(height, width, CV_32FC3);
  cv::RNG rng(prnu_seed);
  rng.fill(prnu_, cv::RNG::NORMAL, 1.0, options.sensor.prnu);
}

double SensorModel::ToneCurve(double x) const {
  return options_.optics.srgb ? SrgbEncode(x) : std::clamp(x, 0.0, 1.0);
}

double SensorModel::Electrons(double radiance, double exposure_s) const {
  const double sensitivity =
      options_.sensor.full_well_e / (options_.exposure.saturation_exposure_ms * 1e-3);
  return std::max(0.0, radiance) * sensitivity * exposure_s;
}

double SensorModel::PredictedLevel(double radiance, const ExposureSetting& s, int c) const {
  const double e = std::min(Electrons(radiance, s.exposure_s), options_.sensor.full_well_e);
  const double dn = std::min(max_dn_, s.gain * e / e_per_dn_);
  return 255.0 * ToneCurve(white_balance_[c] * dn / max_dn_);
}

double SensorModel::PredictedSigma(double radiance, const ExposureSetting& s, int c) const {
  const double e = std::min(Electrons(radiance, s.exposure_s), options_.sensor.full_well_e);
  const double g = s.gain;
  const double r = options_.sensor.read_noise_dn;
  // Raw DN variance: shot + read, both amplified by the gain, + rounding.
  const double var_dn = options_.sensor.noise
                            ? g * g * (e / (e_per_dn_ * e_per_dn_) + r * r) + 1.0 / 12.0
                            : 1.0 / 12.0;
  const double x = white_balance_[c] * g * e / e_per_dn_ / max_dn_;
  const double slope = options_.optics.srgb ? SrgbEncodeSlope(x) : 1.0;
  const double sigma_out = 255.0 * slope * white_balance_[c] * std::sqrt(var_dn) / max_dn_;
  return std::sqrt(sigma_out * sigma_out + 1.0 / 12.0);
}

cv::Mat SensorModel::Develop(const cv::Mat& radiance, const ExposureSetting& s, uint64_t frame_seed,
                             double* mean) const {
  CV_Assert(radiance.type() == CV_32FC3 && radiance.cols == width_ && radiance.rows == height_);
  const SensorOptions& so = options_.sensor;
  const double e_scale = Electrons(1.0, s.exposure_s);
  const int levels = static_cast<int>(max_dn_) + 1;
  // DN -> 8-bit level per channel (white balance + tone curve).
  std::vector<uint8_t> lut(3 * static_cast<size_t>(levels));
  for (int c = 0; c < 3; ++c)
    for (int dn = 0; dn < levels; ++dn)
      lut[c * levels + dn] =
          static_cast<uint8_t>(std::lround(255.0 * ToneCurve(white_balance_[c] * dn / max_dn_)));
  // One standard normal per pixel and channel: above 20 electrons shot and
  // read noise are independent Gaussians and are drawn as their sum,
  //   e' = lambda + sqrt(lambda + (read_noise K)^2) z   (electrons),
  // below it the shot noise is an exact Poisson draw (uniforms) and z is the
  // read noise alone. The full well clips e'.
  cv::Mat z;
  cv::RNG rng(frame_seed);
  if (so.noise) {
    z.create(height_, width_, CV_32FC3);
    rng.fill(z, cv::RNG::NORMAL, 0.0, 1.0);
  }
  const double read_e = so.noise ? so.read_noise_dn * e_per_dn_ : 0.0;  // read noise, electrons
  const double read_e2 = read_e * read_e;
  const double dn_per_e = s.gain / e_per_dn_;
  cv::Mat out(height_, width_, CV_8UC3);
  double luma_sum = 0.0;
  for (int v = 0; v < height_; ++v) {
    const float* L = radiance.ptr<float>(v);
    const float* V = vignetting_.ptr<float>(v);
    const float* P = prnu_.ptr<float>(v);
    const float* zv = so.noise ? z.ptr<float>(v) : nullptr;
    uint8_t* o = out.ptr<uint8_t>(v);
    for (int u = 0; u < width_; ++u) {
      double luma = 0.0;
      for (int c = 0; c < 3; ++c) {
        const int i = 3 * u + c;
        const double lambda = std::max(0.0, static_cast<double>(L[i]) * V[u] * P[i] * e_scale);
        double e = lambda;
        if (so.noise) {
          if (lambda < 20.0) {
            // Exact Poisson (Knuth's product of uniforms), then read noise.
            const double limit = std::exp(-lambda);
            double p = rng.uniform(0.0, 1.0);
            int k = 0;
            while (p > limit) {
              ++k;
              p *= rng.uniform(0.0, 1.0);
            }
            e = k + read_e * zv[i];
          } else {
            e = lambda + std::sqrt(lambda + read_e2) * zv[i];
          }
        }
        e = std::min(e, so.full_well_e);
        const double dn = std::clamp(e * dn_per_e, 0.0, max_dn_);
        const uint8_t y = lut[c * levels + static_cast<int>(dn + 0.5)];
        o[i] = y;
        luma += kLuma[c] * y;
      }
      luma_sum += luma;
    }
  }
  if (mean) *mean = luma_sum / (255.0 * width_ * height_);
  if (options_.optics.jpeg_quality > 0) {
    cv::Mat bgr;
    cv::cvtColor(out, bgr, cv::COLOR_RGB2BGR);
    std::vector<uchar> buf;
    cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, options_.optics.jpeg_quality});
    const cv::Mat dec = cv::imdecode(buf, cv::IMREAD_COLOR);
    cv::cvtColor(dec, out, cv::COLOR_BGR2RGB);
  }
  return out;
}

double SensorModel::PredictMean(const cv::Mat& radiance, const ExposureSetting& s) const {
  CV_Assert(radiance.type() == CV_32FC3 && radiance.cols == width_ && radiance.rows == height_);
  const double e_scale = Electrons(1.0, s.exposure_s);
  double sum = 0.0;
  // Every 2nd pixel is plenty for a mean.
  for (int v = 0; v < height_; v += 2) {
    const float* L = radiance.ptr<float>(v);
    const float* V = vignetting_.ptr<float>(v);
    for (int u = 0; u < width_; u += 2) {
      for (int c = 0; c < 3; ++c) {
        const double e = std::min(L[3 * u + c] * V[u] * e_scale, options_.sensor.full_well_e);
        const double dn = std::min(max_dn_, s.gain * e / e_per_dn_);
        sum += kLuma[c] * 255.0 * ToneCurve(white_balance_[c] * dn / max_dn_);
      }
    }
  }
  const double n = std::ceil(height_ / 2.0) * std::ceil(width_ / 2.0);
  return sum / (255.0 * n);
}

// ---------------------------------------------------------------------------
// Exposure plan (motion blur, rolling shutter)
// ---------------------------------------------------------------------------

ExposurePlan PlanExposure(double t_row0_mid_s, double exposure_s, double line_delay_s, int rows,
                          double motion_px, const MotionBlurOptions& blur,
                          const RollingShutterOptions& shutter) {
  ExposurePlan plan;
  const double readout = line_delay_s * (rows - 1);
  const bool rolling = readout > 0.0;
  const double T = blur.enabled ? exposure_s : 0.0;  // integration window per row
  const double span = T + readout;
  int n = 1;
  if (std::isfinite(motion_px) && motion_px > 0.0)
    n = static_cast<int>(std::ceil(motion_px / blur.max_step_px));
  if (!std::isfinite(motion_px)) n = blur.max_samples;
  n = std::clamp(n, 1, blur.max_samples);
  if (rolling) n = std::max(n, static_cast<int>(std::ceil(shutter.min_bands * span / readout)));
  if (span <= 0.0) n = 1;
  plan.span_begin_s = t_row0_mid_s - T / 2.0;
  plan.cell_s = span > 0.0 ? span / n : 0.0;
  plan.global = !rolling;
  for (int j = 0; j < n; ++j) plan.times.push_back(plan.span_begin_s + (j + 0.5) * plan.cell_s);
  const int nrows = rolling ? rows : 1;
  plan.first_cell.resize(nrows);
  plan.weights.resize(nrows);
  for (int r = 0; r < nrows; ++r) {
    const double a = plan.span_begin_s + r * line_delay_s;
    if (T <= 0.0 || plan.cell_s <= 0.0) {
      // Point sample at the row's mid-exposure time: the cell that holds it.
      const double t_mid = a;
      const int j =
          plan.cell_s > 0.0
              ? std::clamp(static_cast<int>(std::floor((t_mid - plan.span_begin_s) / plan.cell_s)),
                           0, n - 1)
              : 0;
      plan.first_cell[r] = j;
      plan.weights[r] = {1.0f};
      continue;
    }
    const double b = a + T;
    const int j0 =
        std::clamp(static_cast<int>(std::floor((a - plan.span_begin_s) / plan.cell_s)), 0, n - 1);
    const int j1 = std::clamp(
        static_cast<int>(std::ceil((b - plan.span_begin_s) / plan.cell_s)) - 1, j0, n - 1);
    plan.first_cell[r] = j0;
    std::vector<double> w;
    double sum = 0.0;
    for (int j = j0; j <= j1; ++j) {
      const double c0 = plan.span_begin_s + j * plan.cell_s, c1 = c0 + plan.cell_s;
      const double overlap = std::max(0.0, std::min(b, c1) - std::max(a, c0));
      w.push_back(overlap);
      sum += overlap;
    }
    plan.weights[r].resize(w.size());
    for (size_t k = 0; k < w.size(); ++k)
      plan.weights[r][k] = static_cast<float>(sum > 0 ? w[k] / sum : 1.0 / w.size());
  }
  return plan;
}

double MaxPixelMotion(const SE3Spline& spline, const SE3d& T_imu_cam, const Camera& camera,
                      double t0_s, double t1_s, double depth_m) {
  const double lo = spline.t_min(), hi = spline.t_max();
  t0_s = std::clamp(t0_s, lo, hi);
  t1_s = std::clamp(t1_s, lo, hi);
  if (!(t1_s > t0_s)) return 0.0;
  constexpr int kSteps = 8;
  std::vector<SE3d> T_cam_world(kSteps + 1);
  for (int s = 0; s <= kSteps; ++s) {
    auto T = spline.Pose(t0_s + (t1_s - t0_s) * s / kSteps);
    if (!T.ok()) return std::numeric_limits<double>::infinity();
    T_cam_world[s] = (*T * T_imu_cam).inverse();
  }
  const SE3d T_world_cam0 = T_cam_world[0].inverse();
  double worst = 0.0;
  for (int gy = 0; gy < 3; ++gy) {
    for (int gx = 0; gx < 3; ++gx) {
      const Vec2 uv0((0.05 + 0.45 * gx) * (camera.width() - 1),
                     (0.05 + 0.45 * gy) * (camera.height() - 1));
      Vec3 bearing;
      if (!camera.Unproject(uv0, &bearing) || !(bearing.z() > 1e-6)) continue;
      const Vec3 p_world = T_world_cam0 * (bearing * (depth_m / bearing.z()));
      Vec2 prev = uv0;
      double length = 0.0;
      for (int s = 1; s <= kSteps; ++s) {
        Vec2 uv;
        const Vec3 p_cam = T_cam_world[s] * p_world;
        if (!(p_cam.z() > 1e-3) || !camera.Project(p_cam, &uv))
          return std::numeric_limits<double>::infinity();
        length += (uv - prev).norm();
        prev = uv;
      }
      worst = std::max(worst, length);
    }
  }
  return worst;
}

double NearDepth(const cv::Mat& depth) {
  if (depth.empty() || depth.type() != CV_32FC1) return 0.0;
  std::vector<float> d;
  d.reserve(static_cast<size_t>(depth.rows / 4 + 1) * (depth.cols / 4 + 1));
  for (int v = 0; v < depth.rows; v += 4) {
    const float* row = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; u += 4)
      if (row[u] > 0.0f && std::isfinite(row[u])) d.push_back(row[u]);
  }
  if (d.empty()) return 0.0;
  const size_t k = d.size() / 20;
  std::nth_element(d.begin(), d.begin() + k, d.end());
  return d[k];
}

// ---------------------------------------------------------------------------
// Realistic camera
// ---------------------------------------------------------------------------

RealisticCamera::RealisticCamera(const RealismOptions& options, const RealismDraw& draw,
                                 const Camera& camera, const SE3d& T_imu_cam,
                                 const SE3Spline& spline)
    : options_(options),
      camera_(camera),
      T_imu_cam_(T_imu_cam),
      spline_(spline),
      sensor_(options.camera, draw.white_balance, draw.prnu_seed, camera.width(), camera.height()) {
  readout_s_ = options.camera.rolling_shutter.readout_ms * 1e-3;
  line_delay_s_ = camera.height() > 1 ? readout_s_ / (camera.height() - 1) : 0.0;
  srgb_to_linear_.resize(256);
  for (int i = 0; i < 256; ++i) srgb_to_linear_[i] = static_cast<float>(SrgbDecode(i / 255.0));
}

Result<RenderedView> RealisticCamera::RenderAt(Renderer& renderer, double t_s) const {
  const double t = std::clamp(t_s, spline_.t_min(), spline_.t_max());
  NV_ASSIGN_OR_RETURN(const SE3d T_world_imu, spline_.Pose(t));
  NV_ASSIGN_OR_RETURN(RenderedView view, renderer.Render(T_world_imu * T_imu_cam_, camera_));
  if (view.rgb.type() != CV_8UC3 || view.rgb.cols != camera_.width() ||
      view.rgb.rows != camera_.height())
    return InternalError("renderer returned a " + std::to_string(view.rgb.cols) + "x" +
                         std::to_string(view.rgb.rows) + " image of type " +
                         std::to_string(view.rgb.type()) + ", expected " +
                         std::to_string(camera_.width()) + "x" + std::to_string(camera_.height()) +
                         " RGB8");
  return view;
}

Result<RealisticFrame> RealisticCamera::Render(Renderer& renderer, double t_centre_s,
                                               const ExposureSetting& setting, double near_depth_m,
                                               uint64_t frame_seed) const {
  RealisticFrame f;
  const int H = camera_.height(), W = camera_.width();
  f.t_row0_mid_s = t_centre_s - 0.5 * readout_s_;
  const double T = setting.exposure_s;
  const double depth = near_depth_m > 0.05 ? near_depth_m : 0.5;
  f.motion_px = MaxPixelMotion(spline_, T_imu_cam_, camera_, f.t_row0_mid_s - T / 2,
                               f.t_row0_mid_s + readout_s_ + T / 2, depth);
  f.plan = PlanExposure(f.t_row0_mid_s, T, line_delay_s_, H, f.motion_px,
                        options_.camera.motion_blur, options_.camera.rolling_shutter);
  const ExposurePlan& plan = f.plan;
  cv::Mat acc = cv::Mat::zeros(H, W, CV_32FC3);
  const int n = static_cast<int>(plan.times.size());
  const int middle = n / 2;
  for (int j = 0; j < n; ++j) {
    NV_ASSIGN_OR_RETURN(RenderedView view, RenderAt(renderer, plan.times[j]));
    if (j == middle) f.near_depth_m = NearDepth(view.depth);
    for (int v = 0; v < H; ++v) {
      const int r = plan.global ? 0 : v;
      const int k = j - plan.first_cell[r];
      if (k < 0 || k >= static_cast<int>(plan.weights[r].size())) continue;
      const float w = plan.weights[r][k];
      const uint8_t* src = view.rgb.ptr<uint8_t>(v);
      float* dst = acc.ptr<float>(v);
      for (int i = 0; i < 3 * W; ++i) dst[i] += w * srgb_to_linear_[src[i]];
    }
  }
  f.rgb = sensor_.Develop(acc, setting, frame_seed, &f.mean);
  return f;
}

Result<ExposureSetting> RealisticCamera::Preroll(Renderer& renderer, double t_s,
                                                 double* near_depth_m) const {
  NV_ASSIGN_OR_RETURN(RenderedView view, RenderAt(renderer, t_s));
  if (near_depth_m) *near_depth_m = NearDepth(view.depth);
  const ExposureOptions& o = options_.camera.exposure;
  ExposureSetting s;
  s.exposure_s = o.exposure_ms * 1e-3;
  s.gain = o.gain;
  if (!o.auto_exposure || !o.ae_preroll) return s;
  cv::Mat radiance(camera_.height(), camera_.width(), CV_32FC3);
  for (int v = 0; v < radiance.rows; ++v) {
    const uint8_t* src = view.rgb.ptr<uint8_t>(v);
    float* dst = radiance.ptr<float>(v);
    for (int i = 0; i < 3 * radiance.cols; ++i) dst[i] = srgb_to_linear_[src[i]];
  }
  ExposureOptions full = o;
  full.ae_rate = 1.0;
  for (int it = 0; it < 30; ++it) {
    const double m = sensor_.PredictMean(radiance, s);
    const ExposureSetting next = AeStep(full, options_.camera.optics.srgb, s, s, m);
    if (std::abs(std::log(next.Total() / s.Total())) < 1e-4) {
      s = next;
      break;
    }
    s = next;
  }
  return s;
}

}  // namespace nerfvins::sim
