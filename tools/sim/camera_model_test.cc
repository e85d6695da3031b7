// Tests that measure each effect of the realistic camera (camera_model.h):
// noise against the Poisson-Gaussian model on a flat patch, motion-blur length
// against pixel velocity x exposure, rolling-shutter row times, and the
// auto-exposure's convergence and lag. A synthetic renderer draws a vertical
// edge whose image position follows the camera's x position exactly.
#include "tools/sim/camera_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "tools/sim/random.h"

namespace nerfvins::sim {
namespace {

double SrgbEncode(double l) {
  return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}

/// Renders a vertical edge (dark left, bright right), anti-aliased, whose
/// position is u0 - (f / depth) x_cam: a wall at `depth` metres seen by a
/// camera looking along world z and moving along world x. Depth is constant.
class EdgeRenderer : public Renderer {
 public:
  EdgeRenderer(double u0, double depth, double lo_linear, double hi_linear)
      : u0_(u0), depth_(depth), lo_(lo_linear), hi_(hi_linear) {}
  std::string name() const override { return "edge"; }
  Status LoadMap(const std::string&) override { return Status::Ok(); }
  Result<RenderedView> Render(const SE3d& T, const Camera& cam) override {
    RenderedView v;
    v.camera = cam;
    v.T_map_rendered = T;
    const double edge = EdgeAt(T, cam);
    v.rgb.create(cam.height(), cam.width(), CV_8UC3);
    v.depth = cv::Mat(cam.height(), cam.width(), CV_32FC1, cv::Scalar(depth_));
    for (int u = 0; u < cam.width(); ++u) {
      // Fraction of the pixel [u - 0.5, u + 0.5] right of the edge.
      const double cover = std::clamp(u + 0.5 - edge, 0.0, 1.0);
      const double lin = lo_ + (hi_ - lo_) * cover;
      const uint8_t e = static_cast<uint8_t>(std::lround(255.0 * SrgbEncode(lin)));
      for (int r = 0; r < cam.height(); ++r) v.rgb.at<cv::Vec3b>(r, u) = cv::Vec3b(e, e, e);
    }
    return v;
  }
  double EdgeAt(const SE3d& T, const Camera& cam) const {
    return u0_ - cam.fx() / depth_ * T.p().x();
  }

 private:
  double u0_, depth_, lo_, hi_;
};

/// A spline moving along world x at v m/s (identity rotation), valid on [0, 2] s.
SE3Spline ConstantVelocity(double v) {
  const double dt = 0.05;
  std::vector<Quat> q;
  std::vector<Vec3> p;
  for (int k = 0; k < 44; ++k) {
    q.push_back(Quat::Identity());
    p.push_back(Vec3(v * dt * (k - 1), 0.0, 0.0));  // p(t) = v t exactly
  }
  return *SE3Spline::Create(0.0, dt, q, p, 0.0, 2.0);
}

Camera TestCamera(int w = 200, int h = 60, double f = 100.0) {
  return *Camera::Create(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0, DistortionModel::kNone,
                         Vec4::Zero());
}

/// A camera with no noise, no vignetting, no white balance error, linear
/// output, no JPEG and a fixed exposure: its output is proportional to the
/// exposed radiance.
RealismOptions IdealLinearCamera(double exposure_ms) {
  RealismOptions o = *RealismPreset("d455");
  auto& c = o.camera;
  c.sensor.noise = false;
  c.sensor.prnu = 0.0;
  c.sensor.adc_bits = 16;
  c.optics.vignetting = 0.0;
  c.optics.white_balance_sigma = 0.0;
  c.optics.srgb = false;
  c.optics.jpeg_quality = 0;
  c.exposure.auto_exposure = false;
  c.exposure.exposure_ms = exposure_ms;
  c.exposure.gain = 1.0;
  c.exposure.saturation_exposure_ms = exposure_ms;  // radiance 1 fills the well
  return o;
}

/// Sub-pixel position in row r where the linear profile crosses `level`.
double Crossing(const cv::Mat& rgb, int r, double level) {
  for (int u = 1; u < rgb.cols; ++u) {
    const double a = rgb.at<cv::Vec3b>(r, u - 1)[1], b = rgb.at<cv::Vec3b>(r, u)[1];
    if (a < level && b >= level) return u - 1 + (level - a) / (b - a);
  }
  return std::nan("");
}

TEST(MotionBlur, LengthIsPixelVelocityTimesExposure) {
  // 20 m/s at 2 m with f = 100 px: 1000 px/s.
  const double v = 20.0, depth = 2.0, f = 100.0, speed_px = f * v / depth;
  const SE3Spline spline = ConstantVelocity(v);
  const Camera cam = TestCamera(200, 8, f);
  for (const double T_ms : {5.0, 10.0, 20.0}) {
    const RealismOptions o = IdealLinearCamera(T_ms);
    const RealismDraw draw = DrawRealism(o, 3);
    RealisticCamera camera(o, draw, cam, SE3d(), spline);
    EdgeRenderer edge(100.0 + speed_px * 1.0, depth, 0.1, 0.6);  // at u = 100 at t = 1 s
    ExposureSetting s{T_ms * 1e-3, 1.0};
    auto f_or = camera.Render(edge, 1.0, s, depth, 1);
    ASSERT_TRUE(f_or.ok()) << f_or.status().ToString();
    const RealisticFrame& fr = *f_or;
    // Output levels of the two plateaus (linear: 255 * radiance).
    const double lo = 255.0 * 0.1, hi = 255.0 * 0.6;
    const double u10 = Crossing(fr.rgb, 4, lo + 0.1 * (hi - lo));
    const double u90 = Crossing(fr.rgb, 4, lo + 0.9 * (hi - lo));
    const double length = (u90 - u10) / 0.8;  // a box blur's 10-90 % width is 0.8 of its length
    const double expected = speed_px * T_ms * 1e-3;
    EXPECT_NEAR(length, expected, std::max(0.4, 0.04 * expected)) << T_ms << " ms";
    // Sub-samples at most a pixel apart, from the estimated motion.
    EXPECT_NEAR(fr.motion_px, expected, 0.01 * expected);
    EXPECT_NEAR(static_cast<double>(fr.plan.times.size()), expected, 1.0);
    // The blur is centred on the mid-exposure position.
    const double u50 = Crossing(fr.rgb, 4, 0.5 * (lo + hi));
    SE3d T_mid;
    T_mid = SE3d(Quat::Identity(), Vec3(v * 1.0, 0, 0));
    EXPECT_NEAR(u50, edge.EdgeAt(T_mid, cam), 0.3) << T_ms << " ms";
  }
  // No blur when disabled: one render, a sharp edge.
  RealismOptions o = IdealLinearCamera(20.0);
  o.camera.motion_blur.enabled = false;
  RealisticCamera camera(o, DrawRealism(o, 3), cam, SE3d(), spline);
  EdgeRenderer edge(100.0 + speed_px * 1.0, depth, 0.1, 0.6);
  auto fr = camera.Render(edge, 1.0, ExposureSetting{0.02, 1.0}, depth, 1);
  ASSERT_TRUE(fr.ok());
  EXPECT_EQ(fr->plan.times.size(), 1u);
  const double lo = 255.0 * 0.1, hi = 255.0 * 0.6;
  // An anti-aliased edge: 0.8 to 1.6 px between the 10 % and 90 % crossings.
  EXPECT_LT(Crossing(fr->rgb, 4, lo + 0.9 * (hi - lo)) - Crossing(fr->rgb, 4, lo + 0.1 * (hi - lo)),
            1.7);
}

TEST(RollingShutter, EachRowShowsTheSceneAtItsOwnTime) {
  const double v = 20.0, depth = 2.0, f = 100.0;
  const SE3Spline spline = ConstantVelocity(v);
  const Camera cam = TestCamera(200, 60, f);
  for (const bool blur : {false, true}) {
    RealismOptions o = IdealLinearCamera(2.0);
    o.camera.rolling_shutter.readout_ms = 25.0;
    o.camera.motion_blur.enabled = blur;
    RealisticCamera camera(o, DrawRealism(o, 3), cam, SE3d(), spline);
    EXPECT_DOUBLE_EQ(camera.readout_s(), 0.025);
    EXPECT_DOUBLE_EQ(camera.line_delay_s(), 0.025 / 59);
    EdgeRenderer edge(100.0 + f / depth * v * 1.0, depth, 0.1, 0.6);
    const double t_centre = 1.0;
    auto fr = camera.Render(edge, t_centre, ExposureSetting{0.002, 1.0}, depth, 1);
    ASSERT_TRUE(fr.ok()) << fr.status().ToString();
    // Row 0 is captured half a readout before the centre row.
    EXPECT_NEAR(fr->t_row0_mid_s, t_centre - 0.0125, 1e-12);
    // At least 16 distinct render times over the 25 ms readout.
    int in_readout = 0;
    for (const double t : fr->plan.times)
      in_readout += t >= fr->t_row0_mid_s && t <= fr->t_row0_mid_s + 0.025;
    EXPECT_GE(in_readout, 16);
    const double lo = 255.0 * 0.1, hi = 255.0 * 0.6;
    double max_err = 0.0;
    for (int r = 0; r < cam.height(); ++r) {
      const double t_r = fr->t_row0_mid_s + r * camera.line_delay_s();
      const double expected = edge.EdgeAt(SE3d(Quat::Identity(), Vec3(v * t_r, 0, 0)), cam);
      const double u50 = Crossing(fr->rgb, r, 0.5 * (lo + hi));
      max_err = std::max(max_err, std::abs(u50 - expected));
    }
    // Render times are quantized to cells of <= 1 px of motion.
    EXPECT_LT(max_err, 0.55) << (blur ? "with blur" : "without blur");
    // The edge is slanted by the readout: 25 px between the first and last row.
    EXPECT_NEAR(Crossing(fr->rgb, 0, 0.5 * (lo + hi)) - Crossing(fr->rgb, 59, 0.5 * (lo + hi)),
                f / depth * v * 0.025, 1.0);
  }
}

TEST(ExposurePlan, CellsAndWeights) {
  MotionBlurOptions blur;
  RollingShutterOptions rs;
  // Global shutter: n = ceil(motion / step), equal weights.
  ExposurePlan p = PlanExposure(1.0, 0.010, 0.0, 240, 3.2, blur, rs);
  ASSERT_EQ(p.times.size(), 4u);
  EXPECT_TRUE(p.global);
  EXPECT_NEAR(p.times.front(), 1.0 - 0.005 + 0.00125, 1e-12);
  EXPECT_NEAR(p.times.back(), 1.0 + 0.005 - 0.00125, 1e-12);
  ASSERT_EQ(p.weights.size(), 1u);
  for (float w : p.weights[0]) EXPECT_FLOAT_EQ(w, 0.25f);
  // Capped at max_samples.
  blur.max_samples = 10;
  EXPECT_EQ(PlanExposure(1.0, 0.010, 0.0, 240, 1e6, blur, rs).times.size(), 10u);
  // No motion: one render.
  EXPECT_EQ(PlanExposure(1.0, 0.010, 0.0, 240, 0.0, blur, rs).times.size(), 1u);
  // Rolling shutter: >= min_bands over the readout, each row's weights sum
  // to 1 and cover exactly its own window.
  rs.min_bands = 16;
  const double line = 0.025 / 239;
  p = PlanExposure(2.0, 0.004, line, 240, 0.0, blur, rs);
  EXPECT_FALSE(p.global);
  EXPECT_GE(static_cast<int>(p.times.size()), static_cast<int>(std::ceil(16 * 0.029 / 0.025)));
  for (int r = 0; r < 240; r += 17) {
    double sum = 0.0, mean_t = 0.0;
    for (size_t k = 0; k < p.weights[r].size(); ++k) {
      sum += p.weights[r][k];
      mean_t += p.weights[r][k] * p.times[p.first_cell[r] + k];
    }
    EXPECT_NEAR(sum, 1.0, 1e-6);
    EXPECT_NEAR(mean_t, 2.0 + r * line, 0.5 * p.cell_s) << r;
  }
}

TEST(SensorNoise, SigmaOnAFlatPatchMatchesThePoissonGaussianModel) {
  const int W = 128, H = 96;
  int tested = 0;
  for (const bool srgb : {false, true}) {
    RealismOptions o = *RealismPreset("d455");
    o.camera.sensor.prnu = 0.0;  // temporal noise only (PRNU is fixed pattern)
    o.camera.optics.vignetting = 0.0;
    o.camera.optics.white_balance_sigma = 0.0;
    o.camera.optics.jpeg_quality = 0;
    o.camera.optics.srgb = srgb;
    const SensorModel sensor(o.camera, Vec3::Ones(), 11, W, H);
    for (const double L : {0.01, 0.05, 0.2, 0.6}) {
      for (const double gain : {1.0, 4.0}) {
        ExposureSetting s{0.001 * (srgb ? 1.5 : 1.0), gain};
        if (sensor.Electrons(L, s.exposure_s) * gain > 0.9 * o.camera.sensor.full_well_e) continue;
        const cv::Mat radiance(H, W, CV_32FC3, cv::Scalar::all(L));
        const cv::Mat img = sensor.Develop(radiance, s, DeriveSeed(5, 1000 * L + gain), nullptr);
        for (int c = 0; c < 3; ++c) {
          const double model = sensor.PredictedSigma(L, s, c);
          const double level = sensor.PredictedLevel(L, s, c);
          // The model holds away from clipping, and where the noise (not the
          // 8-bit rounding) dominates.
          if (level < 4 * model || level > 255 - 4 * model || model < 0.8) continue;
          ++tested;
          double sum = 0, sum2 = 0;
          for (int v = 0; v < H; ++v)
            for (int u = 0; u < W; ++u) {
              const double y = img.at<cv::Vec3b>(v, u)[c];
              sum += y, sum2 += y * y;
            }
          const double n = W * H, mean = sum / n;
          const double sigma = std::sqrt(sum2 / n - mean * mean);
          EXPECT_NEAR(mean, level, 0.25 + 0.05 * model)
              << "L " << L << " gain " << gain << " srgb " << srgb;
          // 12288 samples: the std is measured to ~1 %; 6 % covers the
          // linearization of the tone curve over the noise.
          EXPECT_NEAR(sigma, model, 0.06 * model)
              << "L " << L << " gain " << gain << " srgb " << srgb << " c " << c;
        }
      }
    }
  }
  EXPECT_GE(tested, 24);  // most (L, gain, tone curve, channel) combinations
}

TEST(SensorNoise, FixedPatternVignettingAndWhiteBalance) {
  RealismOptions o = *RealismPreset("d455");
  const SensorModel sensor(o.camera, Vec3(1.05, 1.0, 0.97), 11, 424, 240);
  cv::Scalar mean, sd;
  cv::meanStdDev(sensor.prnu().reshape(1), mean, sd);
  EXPECT_NEAR(mean[0], 1.0, 1e-3);
  EXPECT_NEAR(sd[0], 0.005, 0.0002);  // 305k samples
  const cv::Mat& V = sensor.vignetting();
  EXPECT_FLOAT_EQ(V.at<float>(0, 0), 0.7f);  // 30 % at the corners
  EXPECT_FLOAT_EQ(V.at<float>(239, 423), 0.7f);
  EXPECT_NEAR(V.at<float>(120, 212), 1.0, 1e-5);
  // White balance scales the channels.
  const ExposureSetting s{0.002, 1.0};
  EXPECT_GT(sensor.PredictedLevel(0.1, s, 0), sensor.PredictedLevel(0.1, s, 1));
  EXPECT_LT(sensor.PredictedLevel(0.1, s, 2), sensor.PredictedLevel(0.1, s, 1));
  // Same seed, same frame; JPEG on.
  const cv::Mat radiance(240, 424, CV_32FC3, cv::Scalar(0.1, 0.2, 0.3));
  const cv::Mat a = sensor.Develop(radiance, s, 9, nullptr),
                b = sensor.Develop(radiance, s, 9, nullptr);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, sensor.Develop(radiance, s, 10, nullptr), cv::NORM_INF), 0.0);
}

/// Simulates the AE on a flat scene of radiance L(k) (frame k), in order.
std::vector<ExposureSetting> RunAe(const RealismOptions& o, const SensorModel& sensor,
                                   const std::vector<double>& L, std::vector<double>* means) {
  const cv::Mat first(sensor.height(), sensor.width(), CV_32FC3, cv::Scalar::all(L[0]));
  // Pre-roll: converged on frame 0.
  ExposureSetting s{o.camera.exposure.exposure_ms * 1e-3, o.camera.exposure.gain};
  ExposureOptions full = o.camera.exposure;
  full.ae_rate = 1.0;
  for (int i = 0; i < 30; ++i) s = AeStep(full, true, s, s, sensor.PredictMean(first, s));
  ExposureSchedule schedule(o.camera.exposure, true, s, 1.0);
  std::vector<ExposureSetting> out;
  for (size_t k = 0; k < L.size(); ++k) {
    ExposureSetting sk;
    double depth;
    EXPECT_TRUE(schedule.Wait(static_cast<int>(k), &sk, &depth));
    const cv::Mat rad(sensor.height(), sensor.width(), CV_32FC3, cv::Scalar::all(L[k]));
    const double m = sensor.PredictMean(rad, sk);
    schedule.Publish(static_cast<int>(k), m, 1.0);
    out.push_back(sk);
    means->push_back(m);
  }
  return out;
}

TEST(AutoExposure, ConvergesToTheTargetWithTheLagOfARealLoop) {
  RealismOptions o = *RealismPreset("d455");
  o.camera.optics.vignetting = 0.0;
  const SensorModel sensor(o.camera, Vec3::Ones(), 1, 64, 48);
  const double target = o.camera.exposure.target_mean;
  // Bright view, then (frame 30) a view 4x darker, then (frame 70) 30x
  // darker than that: beyond the exposure and gain limits.
  std::vector<double> L;
  for (int k = 0; k < 110; ++k) L.push_back(k < 30 ? 0.2 : (k < 70 ? 0.05 : 0.05 / 30));
  std::vector<double> means;
  const std::vector<ExposureSetting> s = RunAe(o, sensor, L, &means);
  EXPECT_NEAR(means[29], target, 0.005);
  // The step: the two frames of latency keep the old exposure and are dark.
  const int lag = o.camera.exposure.ae_latency_frames;
  for (int k = 30; k < 30 + lag; ++k) {
    EXPECT_DOUBLE_EQ(s[k].Total(), s[29].Total()) << k;
    EXPECT_LT(means[k], 0.7 * target) << k;
  }
  EXPECT_GT(s[30 + lag].Total(), 1.3 * s[29].Total());  // then it reacts
  // Converges (within 3 % of the target) within 15 frames, without
  // overshooting by more than 3 %.
  int converged = -1;
  for (int k = 30; k < 70; ++k) {
    EXPECT_LT(means[k], target * 1.03) << k;
    if (converged < 0 && std::abs(means[k] - target) < 0.03 * target) converged = k;
  }
  ASSERT_GE(converged, 0);
  EXPECT_LE(converged - 30, 15);
  EXPECT_GE(converged - 30, lag + 2);                     // a lag of a few frames, not instant
  EXPECT_NEAR(s[69].Total() / s[29].Total(), 4.0, 0.25);  // ~4x the exposure (tone curve)
  // Too dark for the limits: max exposure, max gain.
  EXPECT_NEAR(s[109].exposure_s, o.camera.exposure.max_exposure_ms * 1e-3, 1e-12);
  EXPECT_NEAR(s[109].gain, o.camera.exposure.max_gain, 1e-9);
  // Exposure first, then gain.
  for (const ExposureSetting& x : s) {
    EXPECT_GE(x.exposure_s, o.camera.exposure.min_exposure_ms * 1e-3 - 1e-15);
    if (x.gain > o.camera.exposure.min_gain + 1e-9) {
      EXPECT_NEAR(x.exposure_s, o.camera.exposure.max_exposure_ms * 1e-3, 1e-12);
    }
  }
}

TEST(AutoExposure, ScheduleDoesNotDependOnTheThreads) {
  RealismOptions o = *RealismPreset("d455");
  const SensorModel sensor(o.camera, Vec3::Ones(), 1, 32, 24);
  std::vector<double> L;
  for (int k = 0; k < 60; ++k) L.push_back(0.02 + 0.3 * (k % 17) / 17.0);
  std::vector<double> means;
  const std::vector<ExposureSetting> serial = RunAe(o, sensor, L, &means);
  // Three workers taking frames in order, publishing whenever they finish.
  ExposureSchedule schedule(o.camera.exposure, true, serial[0], 1.0);
  std::vector<ExposureSetting> parallel(L.size());
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k; (k = next.fetch_add(1)) < static_cast<int>(L.size());) {
      ExposureSetting sk;
      double d;
      ASSERT_TRUE(schedule.Wait(k, &sk, &d));
      std::this_thread::sleep_for(std::chrono::microseconds(100 * (k % 3)));
      const cv::Mat rad(sensor.height(), sensor.width(), CV_32FC3, cv::Scalar::all(L[k]));
      schedule.Publish(k, sensor.PredictMean(rad, sk), 1.0);
      parallel[k] = sk;
    }
  };
  std::thread a(worker), b(worker), c(worker);
  a.join(), b.join(), c.join();
  for (size_t k = 0; k < L.size(); ++k)
    EXPECT_DOUBLE_EQ(parallel[k].Total(), serial[k].Total()) << k;
  // Abort wakes a waiter.
  ExposureSchedule stuck(o.camera.exposure, true, serial[0], 1.0);
  std::thread waiter([&] {
    ExposureSetting sk;
    double d;
    EXPECT_FALSE(stuck.Wait(10, &sk, &d));
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  stuck.Abort();
  waiter.join();
}

}  // namespace
}  // namespace nerfvins::sim
