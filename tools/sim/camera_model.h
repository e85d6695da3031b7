// The simulated camera between the renderer and the PNG file: exposure and
// auto-exposure, motion blur and rolling shutter (the render integrated along
// the true trajectory), sensor noise and the image processing
// (tools/sim/realism.h holds the options).
//
// Image formation of one frame (per pixel x, colour channel c):
//   radiance    L(x, t)    linear RGB from the renderer (sRGB-decoded; 1 = a
//                          white surface at the renderer's full scale)
//   exposure    Lbar(x)  = (1 / T) integral over row r's window of L(x, t) dt,
//               row r of H exposes [t_r - T/2, t_r + T/2],
//               t_r = t_row0 + r * line_delay,  line_delay = readout / (H - 1)
//   electrons   lambda   = Lbar * V(x) * P(x, c) * (full_well / T_sat) * T
//               V = 1 - vignetting (r / r_corner)^2, P ~ N(1, prnu^2) fixed per run,
//               T_sat = saturation_exposure (the sensitivity)
//               e ~ Poisson(lambda)
//   raw         DN = round(g * min(e + K n_read, full_well) / K),  n_read ~ N(0, read_noise^2)
//               (read noise in DN at unit gain), K = full_well / (2^bits - 1)
//               electrons per DN, clipped to [0, 2^bits - 1]
//   output      y = round(255 * srgb(min(1, wb_c * DN / (2^bits - 1))))
//               then a JPEG encode + decode at the configured quality
// (Poisson-Gaussian model: Foi et al. 2008, IEEE TIP 17(10); photon transfer
// as in EMVA 1288.) Shot noise is drawn exactly for lambda < 20 electrons and
// by its Gaussian limit N(lambda, lambda) above.
//
// Auto-exposure (AeStep): with E = T g the total exposure, a frame k metered
// at setting E_k with mean output level m_k (luma / 255) asks for
//     D_k = E_k (target / m_k)^gamma        (gamma = 2.2 with the sRGB response)
// and the exposure moves a fraction `ae_rate` of the way there in log space,
// `ae_latency_frames` frames later:
//     log E_{k+1} = log E_k + ae_rate (log D_{k+1-L} - log E_k).
// E is split exposure-first: T = clamp(E / g_min, T_min, T_max), g = clamp(E / T,
// g_min, g_max). A step from a bright to a dark view therefore darkens the
// image for L frames and recovers over ~1 / ae_rate more.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <opencv2/core.hpp>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/interfaces/renderer.h"
#include "tools/sim/realism.h"
#include "tools/sim/se3_spline.h"

namespace nerfvins::sim {

struct ExposureSetting {
  double exposure_s = 0.008;  ///< exposure time, seconds
  double gain = 1.0;          ///< analogue gain
  double Total() const { return exposure_s * gain; }
};

/// E = T g split exposure-first (see the file comment), within the limits.
ExposureSetting SplitExposure(const ExposureOptions& o, double total_s);

/// One AE update: from the current setting `current`, given that a frame
/// exposed with `metered` showed mean level `metered_mean` (0..1).
ExposureSetting AeStep(const ExposureOptions& o, bool srgb, const ExposureSetting& current,
                       const ExposureSetting& metered, double metered_mean);

/// The AE over a sequence of frames, for workers that render frames in
/// parallel: frame k's setting is known once frame k - L has published its
/// mean (L = ae_latency_frames), whichever thread rendered it, so the
/// settings do not depend on the thread count. With auto-exposure off every
/// frame gets the fixed setting.
class ExposureSchedule {
 public:
  ExposureSchedule(const ExposureOptions& options, bool srgb, const ExposureSetting& initial,
                   double initial_near_depth_m);
  /// Blocks until frame k's setting is known. False once Abort() was called.
  bool Wait(int k, ExposureSetting* setting, double* near_depth_m);
  /// Frame k's statistics: mean output level and the near depth of its view.
  void Publish(int k, double mean, double near_depth_m);
  /// Wakes every waiter (a worker failed).
  void Abort();

 private:
  bool Ready(int k) const;  // with mu_ held
  ExposureOptions options_;
  bool srgb_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool aborted_ = false;
  std::vector<ExposureSetting> settings_;  // settings_[k] known for k < size
  std::vector<double> means_;              // published statistics (NaN = not yet)
  std::vector<double> depths_;
  double initial_depth_;
};

/// The sensor and image processing of one run (fixed pattern noise, white
/// balance and vignetting drawn / computed once).
class SensorModel {
 public:
  SensorModel(const CameraRealismOptions& options, const Vec3& white_balance, uint64_t prnu_seed,
              int width, int height);

  /// Develops a frame: radiance CV_32FC3 (linear RGB, width x height) ->
  /// CV_8UC3 RGB after the JPEG round trip. *mean (optional) = luma mean / 255
  /// of the 8-bit frame before JPEG (what the AE meters).
  cv::Mat Develop(const cv::Mat& radiance, const ExposureSetting& setting, uint64_t frame_seed,
                  double* mean) const;
  /// The mean Develop reports, without noise (AE pre-roll).
  double PredictMean(const cv::Mat& radiance, const ExposureSetting& setting) const;

  /// Expected electrons of a pixel of radiance L at the image centre (no PRNU).
  double Electrons(double radiance, double exposure_s) const;
  /// Noise-free 8-bit level (pre-JPEG, before rounding) and its standard deviation (temporal
  /// noise: shot + read + raw and 8-bit quantization, propagated through the
  /// tone curve; no PRNU) for radiance L at the image centre, channel c.
  double PredictedLevel(double radiance, const ExposureSetting& setting, int channel) const;
  double PredictedSigma(double radiance, const ExposureSetting& setting, int channel) const;

  int width() const { return width_; }
  int height() const { return height_; }
  const cv::Mat& vignetting() const { return vignetting_; }  ///< CV_32FC1
  const cv::Mat& prnu() const { return prnu_; }              ///< CV_32FC3 gains

 private:
  double ToneCurve(double x) const;  // [0,1] -> [0,1]
  CameraRealismOptions options_;
  Vec3 white_balance_;
  int width_, height_;
  double max_dn_;
  double e_per_dn_;
  cv::Mat vignetting_;
  cv::Mat prnu_;
};

/// The render times of one frame and each row's weights: the frame's
/// exposure span [t_row0 - T/2, t_last + T/2] is cut into n equal cells, the
/// renderer is called at each cell's centre, and row r averages the cells by
/// their overlap with its window (a box filter in time, exact for the
/// piecewise-constant approximation between sub-samples).
struct ExposurePlan {
  std::vector<double> times;  ///< render times, spline seconds (cell centres)
  double cell_s = 0.0;
  double span_begin_s = 0.0;
  /// Row r's weights on cells first_cell[r] .. first_cell[r] + weights[r].size() - 1
  /// (sum 1). A global shutter has one entry for all rows.
  std::vector<int> first_cell;
  std::vector<std::vector<float>> weights;
  bool global = true;
};

/// n = max(1, ceil(motion_px / max_step_px)), and with a rolling shutter at
/// least min_bands cells over the readout; capped at max_samples (the rolling
/// shutter's band count wins over the cap). Blur disabled: each row takes the
/// single cell that holds its mid-exposure time.
ExposurePlan PlanExposure(double t_row0_mid_s, double exposure_s, double line_delay_s, int rows,
                          double motion_px, const MotionBlurOptions& blur,
                          const RollingShutterOptions& shutter);

/// Largest image-path length (px) of 9 probe points (a 3 x 3 grid over the
/// image, at depth `depth_m` along the optical axis) while the camera
/// T_world_imu(t) T_imu_cam moves over [t0, t1] (8 steps).
double MaxPixelMotion(const SE3Spline& spline, const SE3d& T_imu_cam, const Camera& camera,
                      double t0_s, double t1_s, double depth_m);

/// One simulated frame.
struct RealisticFrame {
  cv::Mat rgb;              ///< CV_8UC3 RGB, developed
  double mean = 0.0;        ///< AE metering (SensorModel::Develop)
  double near_depth_m = 0;  ///< 5th percentile of the view's depth (0 = none)
  double t_row0_mid_s = 0;  ///< mid-exposure of row 0, spline seconds
  double motion_px = 0;     ///< MaxPixelMotion over the span
  ExposurePlan plan;
};

/// Renders frames of the realistic camera: the renderer is called at each
/// sub-sample time of the frame's plan with T_world_cam = T_world_imu(t)
/// T_imu_cam, the sRGB output linearized and accumulated per row, then
/// developed by the sensor model.
class RealisticCamera {
 public:
  RealisticCamera(const RealismOptions& options, const RealismDraw& draw, const Camera& camera,
                  const SE3d& T_imu_cam, const SE3Spline& spline);

  /// The frame whose centre row is mid-exposure at t_centre_s (spline time).
  Result<RealisticFrame> Render(Renderer& renderer, double t_centre_s,
                                const ExposureSetting& setting, double near_depth_m,
                                uint64_t frame_seed) const;
  /// The AE's converged setting on the view at t_s (with the fixed setting
  /// when auto-exposure is off), and that view's near depth.
  Result<ExposureSetting> Preroll(Renderer& renderer, double t_s, double* near_depth_m) const;

  double readout_s() const { return readout_s_; }
  double line_delay_s() const { return line_delay_s_; }
  const SensorModel& sensor() const { return sensor_; }

 private:
  Result<RenderedView> RenderAt(Renderer& renderer, double t_s) const;
  RealismOptions options_;
  Camera camera_;
  SE3d T_imu_cam_;
  const SE3Spline& spline_;
  SensorModel sensor_;
  double readout_s_, line_delay_s_;
  std::vector<float> srgb_to_linear_;  // 256 entries
};

/// 5th percentile of the positive depths of a CV_32FC1 image (every 4th
/// pixel); 0 if none.
double NearDepth(const cv::Mat& depth);

}  // namespace nerfvins::sim
