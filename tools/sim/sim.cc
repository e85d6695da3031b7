#include "tools/sim/sim.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tools/sim/camera_model.h"
#include "tools/sim/imu_synth.h"
#include "tools/sim/random.h"

namespace nerfvins::sim {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string Num(double v, int precision = 10) {
  std::ostringstream os;
  os.precision(precision);
  os << v;
  return os.str();
}

// %.17g: exact round trip of a double (deterministic text).
std::string G17(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

bool FileExists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

Status WriteText(const fs::path& path, const std::string& text) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec)
    return InternalError("cannot create " + path.parent_path().string() + ": " + ec.message());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return InternalError("cannot write " + path.string());
  out << text;
  if (!out) return InternalError("write failed for " + path.string());
  return Status::Ok();
}

// EuRoC's flat row-major "data: [..]" of a 4x4 matrix.
std::string FlatMatrix(const Mat4& T) {
  std::ostringstream os;
  os << "[";
  for (int r = 0; r < 4; ++r) {
    if (r > 0) os << "\n         ";
    for (int c = 0; c < 4; ++c) os << G17(T(r, c)) << (r == 3 && c == 3 ? "]" : ", ");
  }
  return os.str();
}

// EuRoC-style sensor.yaml files.
std::string CameraSensorYaml(const CameraCalibration& calib, double rate_hz) {
  const Camera& cam = calib.camera;
  std::ostringstream os;
  os << "# General sensor definitions.\n"
     << "sensor_type: camera\n"
     << "comment: nerfvins-sim rendered camera (D455 model scaled)\n\n"
     << "# Sensor extrinsics wrt. the body-frame (body = imu0): T_BS = T_imu_cam.\n"
     << "T_BS:\n  cols: 4\n  rows: 4\n  data: " << FlatMatrix(calib.T_imu_cam.matrix())
     << "\n\n# Camera specific definitions.\n"
     << "rate_hz: " << G17(rate_hz) << "\n"
     << "resolution: [" << cam.width() << ", " << cam.height() << "]\n"
     << "camera_model: pinhole\n"
     << "intrinsics: [" << G17(cam.fx()) << ", " << G17(cam.fy()) << ", " << G17(cam.cx()) << ", "
     << G17(cam.cy()) << "] #fu, fv, cu, cv\n";
  const Vec4 d = cam.distortion();
  switch (cam.model()) {
    case DistortionModel::kRadtan:
      os << "distortion_model: radial-tangential\n";
      break;
    case DistortionModel::kEquidistant:
      os << "distortion_model: equidistant\n";
      break;
    case DistortionModel::kNone:
      os << "distortion_model: none\n";
      break;
  }
  os << "distortion_coefficients: [" << G17(d[0]) << ", " << G17(d[1]) << ", " << G17(d[2]) << ", "
     << G17(d[3]) << "]\n"
     << "# t_imu = t_cam + timeshift_cam_imu (Kalibr)\n"
     << "timeshift_cam_imu: " << G17(calib.time_offset_s) << "\n";
  return os.str();
}

std::string ImuSensorYaml(const ImuNoise& n, double rate_hz) {
  std::ostringstream os;
  os << "# General sensor definitions.\n"
     << "sensor_type: imu\n"
     << "comment: nerfvins-sim IMU (noise as simulated)\n\n"
     << "# Sensor extrinsics wrt. the body-frame (body = imu0).\n"
     << "T_BS:\n  cols: 4\n  rows: 4\n  data: " << FlatMatrix(Mat4::Identity()) << "\n"
     << "rate_hz: " << G17(rate_hz) << "\n\n"
     << "# inertial sensor noise model parameters (static)\n"
     << "gyroscope_noise_density: " << G17(n.gyro_noise_density)
     << "     # [ rad / s / sqrt(Hz) ]   ( gyro \"white noise\" )\n"
     << "gyroscope_random_walk: " << G17(n.gyro_random_walk)
     << "       # [ rad / s^2 / sqrt(Hz) ] ( gyro bias diffusion )\n"
     << "accelerometer_noise_density: " << G17(n.accel_noise_density)
     << "  # [ m / s^2 / sqrt(Hz) ]   ( accel \"white noise\" )\n"
     << "accelerometer_random_walk: " << G17(n.accel_random_walk)
     << "    # [ m / s^3 / sqrt(Hz) ].  ( accel bias diffusion )\n";
  return os.str();
}

std::string GroundTruthSensorYaml() {
  return "# Ground truth of the simulated body (= imu0): pose, velocity and the true\n"
         "# IMU biases at every IMU stamp, exact (no noise).\n"
         "sensor_type: visual-inertial\n"
         "comment: nerfvins-sim ground truth (spline state and simulated biases)\n\n"
         "T_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0,\n"
         "         0.0, 1.0, 0.0, 0.0,\n"
         "         0.0, 0.0, 1.0, 0.0,\n"
         "         0.0, 0.0, 0.0, 1.0]\n";
}

// Progress on stderr: \r-updated line on a terminal, else a line every 5 s.
class Progress {
 public:
  Progress(bool enabled, int total) : enabled_(enabled), total_(total), t0_(Clock::now()) {
    tty_ = enabled && ::isatty(STDERR_FILENO);
  }
  void Update(int done, bool final = false) {
    if (!enabled_) return;
    const double el = SecondsSince(t0_);
    if (!final && el - last_ < (tty_ ? 0.25 : 5.0)) return;
    last_ = el;
    const double rate = el > 0 ? done / el : 0.0;
    const double eta = rate > 0 ? (total_ - done) / rate : 0.0;
    std::fprintf(stderr, "%s[nerfvins-sim] frames %d/%d (%.0f%%), %.1f frames/s, ETA %.0f s%s",
                 tty_ ? "\r" : "", done, total_, total_ > 0 ? 100.0 * done / total_ : 100.0, rate,
                 eta, tty_ ? (final ? "\n" : "") : "\n");
    std::fflush(stderr);
  }

 private:
  bool enabled_;
  bool tty_ = false;
  int total_;
  Clock::time_point t0_;
  double last_ = -1e9;
};

Status CheckRange(const char* key, double v, double lo, double hi, bool lo_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!ok)
    return InvalidArgumentError(std::string("sim.") + key + " must be in " + (lo_open ? "(" : "[") +
                                Num(lo) + ", " + Num(hi) + "], got " + Num(v));
  return Status::Ok();
}

// Writes one frame: optional grey conversion, noise, PNG. Realistic frames
// are compressed with zlib's RLE strategy: their noise leaves no long matches
// to search for (about 15 % faster, files no larger).
Status WriteFrame(const cv::Mat& rgb, const SimOptions& o, int64_t frame_index,
                  const fs::path& path) {
  cv::Mat img;
  if (o.gray)
    cv::cvtColor(rgb, img, cv::COLOR_RGB2GRAY);
  else
    cv::cvtColor(rgb, img, cv::COLOR_RGB2BGR);
  if (o.image_noise_sigma > 0.0) {
    // cv::RNG (multiply-with-carry, seeded per frame) is deterministic and
    // independent of the thread that renders the frame.
    cv::RNG rng(DeriveSeed(o.seed, 1000 + static_cast<uint64_t>(frame_index)));
    cv::Mat noise(img.size(), CV_MAKETYPE(CV_32F, img.channels()));
    rng.fill(noise, cv::RNG::NORMAL, 0.0, o.image_noise_sigma);
    cv::Mat f;
    img.convertTo(f, CV_32F);
    f += noise;
    f.convertTo(img, CV_8U);  // rounds and saturates to [0, 255]
  }
  std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, o.png_compression};
  if (o.realism.enabled) {
    params.push_back(cv::IMWRITE_PNG_STRATEGY);
    params.push_back(cv::IMWRITE_PNG_STRATEGY_RLE);
  }
  try {
    if (!cv::imwrite(path.string(), img, params))
      return InternalError("cannot write " + path.string());
  } catch (const cv::Exception& e) {
    return InternalError("cannot write " + path.string() + ": " + e.what());
  }
  return Status::Ok();
}

}  // namespace

std::string FindSharedDir() {
  if (const char* env = std::getenv("NERFVINS_SHARED_DIR"); env && *env) {
    return FileExists(env) ? std::string(env) : std::string();
  }
  std::vector<fs::path> candidates = {fs::path("..") / "shared", fs::path("shared")};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path() / ".." / ".." / ".." / "shared");
  for (const fs::path& c : candidates) {
    if (FileExists(c / "data")) return fs::absolute(c, ec).lexically_normal().string();
  }
  return "";
}

std::string FindSharedFile(const std::string& rel) {
  const std::string dir = FindSharedDir();
  if (dir.empty()) return "";
  const fs::path p = fs::path(dir) / rel;
  return FileExists(p) ? p.string() : "";
}

Status SimOptions::Validate() const {
  if (out_dir.empty()) return InvalidArgumentError("sim.out_dir is required");
  if (scene_only) return Status::Ok();
  if (trajectory_path.empty()) return InvalidArgumentError("sim.trajectory_path is required");
  NV_RETURN_IF_ERROR(CheckRange("start_s", start_s, 0.0, 1e7));
  if (!std::isfinite(duration_s))
    return InvalidArgumentError("sim.duration_s must be finite, got " + Num(duration_s));
  NV_RETURN_IF_ERROR(CheckRange("imu_rate_hz", imu_rate_hz, 0.0, 10000.0, true));
  NV_RETURN_IF_ERROR(CheckRange("cam_rate_hz", cam_rate_hz, 0.0, 1000.0, true));
  if (width < 16 || width > 8192 || height < 16 || height > 8192)
    return InvalidArgumentError("sim.resolution must be within [16, 8192] x [16, 8192], got " +
                                std::to_string(width) + "x" + std::to_string(height));
  NV_RETURN_IF_ERROR(CheckRange("image_noise_sigma", image_noise_sigma, 0.0, 100.0));
  if (png_compression < 0 || png_compression > 9)
    return InvalidArgumentError("sim.png_compression must be in [0, 9], got " +
                                std::to_string(png_compression));
  if (num_threads < 1 || num_threads > 64)
    return InvalidArgumentError("sim.num_threads must be in [1, 64], got " +
                                std::to_string(num_threads));
  if (!initial_bias_gyro.allFinite())
    return InvalidArgumentError("sim.initial_bias_gyro must be finite");
  if (!initial_bias_accel.allFinite())
    return InvalidArgumentError("sim.initial_bias_accel must be finite");
  if (renderer.empty()) return InvalidArgumentError("sim.renderer must name a renderer plugin");
  NV_RETURN_IF_ERROR(spline.Validate().WithContext("sim"));
  NV_RETURN_IF_ERROR(realism.Validate().WithContext("sim"));
  if (realism.enabled && image_noise_sigma > 0.0)
    return InvalidArgumentError("sim.image_noise_sigma is for the clean camera only; the '" +
                                realism.preset +
                                "' camera has its own sensor noise (realism camera.sensor)");
  return Status::Ok();
}

std::string SimSummary::BriefReport() const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  os << "nerfvins-sim: " << out_dir << "\n";
  if (num_imu == 0 && num_frames == 0) {
    os << "  scene: " << scene_dir << " (" << seconds_scene << " s)\n";
    return os.str();
  }
  os << "  imu samples: " << num_imu << "  [" << t_first_imu_ns << ", " << t_last_imu_ns << "] ns\n"
     << "  camera frames: " << num_frames << " (" << camera.width() << "x" << camera.height()
     << ")  [" << t_first_frame_ns << ", " << t_last_frame_ns << "] ns\n"
     << "  spline: " << fit.num_control_points << " control points, knot spacing "
     << fit.knot_spacing_s << " s; fit to " << fit.num_poses << " poses: RMS "
     << fit.rms_position_m * 1e3 << " mm / " << fit.rms_rotation_deg << " deg, max "
     << fit.max_position_m * 1e3 << " mm / " << fit.max_rotation_deg << " deg\n"
     << (num_renders > 0 ? "  realism: " + std::to_string(num_renders) + " renders (" +
                               Num(static_cast<double>(num_renders) / std::max(1, num_frames), 3) +
                               " per frame), exposure " + Num(min_exposure_s * 1e3, 4) + ".." +
                               Num(max_exposure_s * 1e3, 4) + " ms, gain " + Num(min_gain, 3) +
                               ".." + Num(max_gain, 3) + "\n"
                         : std::string())
     << "  wall time: scene " << seconds_scene << " s, fit " << seconds_fit << " s, imu "
     << seconds_imu << " s, render " << seconds_render << " s, total " << seconds_total << " s\n";
  return os.str();
}

std::vector<int64_t> CameraStampOffsets(const SE3Spline& spline, int64_t begin_offset_ns,
                                        int64_t end_offset_ns, double cam_rate_hz,
                                        double time_offset_s) {
  std::vector<int64_t> out;
  if (!(cam_rate_hz > 0.0)) return out;
  const int64_t offset_ns = SecToNs(time_offset_s);
  for (int64_t k = 0;; ++k) {
    const int64_t t_cam =
        begin_offset_ns +
        static_cast<int64_t>(std::llround(static_cast<double>(k) * 1e9 / cam_rate_hz));
    const int64_t t_imu = t_cam + offset_ns;
    if (t_imu > end_offset_ns || NsToSec(t_imu) > spline.t_max()) {
      if (t_cam > end_offset_ns) break;
      continue;
    }
    if (t_imu < begin_offset_ns || NsToSec(t_imu) < spline.t_min()) continue;
    out.push_back(t_cam);
  }
  return out;
}

Result<SimInputs> LoadSimInputs(const SimOptions& o) {
  SimInputs in;
  in.cam_path = o.cam_calib_path.empty() ? FindSharedFile(kDefaultCamCalibRel) : o.cam_calib_path;
  if (in.cam_path.empty())
    return NotFoundError(std::string("sim.cam_calib_path not given and the default ") +
                         kDefaultCamCalibRel +
                         " was not found (set NERFVINS_SHARED_DIR or --cam-calib)");
  in.imu_path = o.imu_calib_path.empty() ? FindSharedFile(kDefaultImuCalibRel) : o.imu_calib_path;
  if (in.imu_path.empty())
    return NotFoundError(std::string("sim.imu_calib_path not given and the default ") +
                         kDefaultImuCalibRel +
                         " was not found (set NERFVINS_SHARED_DIR or --imu-calib)");
  NV_ASSIGN_OR_RETURN(in.calib, ReadKalibrCamchain(in.cam_path));
  NV_ASSIGN_OR_RETURN(in.imu_noise, ReadKalibrImu(in.imu_path));
  {
    const Camera& c = in.calib.camera;
    const double sx = static_cast<double>(o.width) / c.width();
    const double sy = static_cast<double>(o.height) / c.height();
    Camera scaled = std::abs(sx - sy) < 1e-12 ? c.Scaled(sx) : c.Resized(o.width, o.height);
    if (scaled.width() != o.width || scaled.height() != o.height)
      scaled = c.Resized(o.width, o.height);
    if (scaled.width() <= 0)
      return InvalidArgumentError(in.cam_path + ": camera cannot be scaled to " +
                                  std::to_string(o.width) + "x" + std::to_string(o.height));
    in.calib.camera = scaled;
  }
  NV_ASSIGN_OR_RETURN(std::vector<StampedPose> poses, ReadTrajectoryAnyFormat(o.trajectory_path));
  if (poses.size() < 4)
    return InvalidArgumentError(o.trajectory_path + ": needs >= 4 poses, got " +
                                std::to_string(poses.size()));
  // Spline time = seconds since the first pose, whose stamp (rounded to 1 us,
  // below the resolution of TUM files) is the origin of every output stamp.
  in.t_origin_ns = static_cast<int64_t>(std::llround(poses.front().t_s * 1e6)) * 1000;
  {
    const double t_first = poses.front().t_s;
    for (StampedPose& p : poses) p.t_s -= t_first;
  }
  {
    const auto t0 = Clock::now();
    auto fitted = SE3Spline::Fit(poses, o.spline, &in.fit);
    if (!fitted.ok()) return fitted.status().WithContext(o.trajectory_path);
    in.spline = std::move(fitted).value();
    in.seconds_fit = SecondsSince(t0);
  }

  return in;
}

Result<SimSummary> RunSim(const SimOptions& o) {
  const auto t_start = Clock::now();
  NV_RETURN_IF_ERROR(o.Validate());
  SimSummary summary;
  const fs::path out(o.out_dir);
  summary.out_dir = out.string();
  summary.scene_dir = (out / "scene").string();

  for (const char* sub : {"mav0", "scene"}) {
    const fs::path p = out / sub;
    if (!FileExists(p)) continue;
    if (!o.overwrite)
      return FailedPreconditionError(p.string() +
                                     " already exists; choose another sim.out_dir or overwrite "
                                     "(--overwrite deletes mav0/ and scene/ first)");
    std::error_code ec;
    fs::remove_all(p, ec);
    if (ec) return InternalError("cannot delete " + p.string() + ": " + ec.message());
  }

  auto write_scene = [&]() -> Status {
    const auto t0 = Clock::now();
    NV_RETURN_IF_ERROR(WriteArTableScene(summary.scene_dir, o.scene, o.lighting));
    summary.seconds_scene = SecondsSince(t0);
    return Status::Ok();
  };
  if (o.scene_only) {
    NV_RETURN_IF_ERROR(write_scene());
    summary.seconds_total = SecondsSince(t_start);
    return summary;
  }

  // ---- Calibration, trajectory + spline ------------------------------------------
  NV_ASSIGN_OR_RETURN(SimInputs inputs, LoadSimInputs(o));
  const std::string& cam_path = inputs.cam_path;
  const std::string& imu_path = inputs.imu_path;
  CameraCalibration calib = inputs.calib;
  const ImuNoise imu_noise = inputs.imu_noise;
  const int64_t t_origin_ns = inputs.t_origin_ns;
  const SE3Spline& spline = inputs.spline;
  summary.camera = calib.camera;
  summary.t_origin_ns = t_origin_ns;
  summary.fit = inputs.fit;
  summary.seconds_fit = inputs.seconds_fit;
  // Realism: `calib` and the simulated IMU noise are the truth; the user has
  // `user_calib` and the Kalibr file's noise figures.
  const bool realism = o.realism.enabled;
  const RealismDraw draw = DrawRealism(o.realism, o.seed);
  const CameraCalibration user_calib = realism ? PerturbCalibration(calib, draw) : calib;

  // ---- Crop -----------------------------------------------------------------------
  const int64_t begin_ns =
      std::max(SecToNs(o.start_s), static_cast<int64_t>(std::ceil(spline.t_min() * 1e9)));
  const int64_t spline_end_ns = static_cast<int64_t>(std::floor(spline.t_max() * 1e9));
  const int64_t end_ns = o.duration_s > 0.0
                             ? std::min(spline_end_ns, SecToNs(o.start_s + o.duration_s))
                             : spline_end_ns;
  if (begin_ns >= end_ns)
    return OutOfRangeError("sim.start_s = " + Num(o.start_s) + " s is past the end of " +
                           o.trajectory_path + " (" + Num(spline.t_max()) + " s long)");

  // ---- Renderer plugin (checked before anything is written) -----------------------
  PluginHostOptions host_options;
  host_options.search_dirs = o.plugin_dirs;
  const PluginHost host(host_options);
  {
    auto lib = host.Load(PluginKind::kRenderer, o.renderer);
    if (!lib.ok()) return lib.status().WithContext("sim: renderer '" + o.renderer + "'");
  }

  // ---- Scene ------------------------------------------------------------------------
  NV_RETURN_IF_ERROR(write_scene());

  // ---- IMU ------------------------------------------------------------------------
  ImuSynthOptions imu_opts;
  imu_opts.rate_hz = o.imu_rate_hz;
  imu_opts.noise = imu_noise;
  imu_opts.add_white_noise = o.imu_white_noise;
  imu_opts.add_bias_walk = o.imu_bias_walk;
  imu_opts.initial_bias_gyro = o.initial_bias_gyro;
  imu_opts.initial_bias_accel = o.initial_bias_accel;
  imu_opts.seed = DeriveSeed(o.seed, 0);
  if (realism) {
    const double k = o.realism.imu.noise_factor;
    imu_opts.noise.gyro_noise_density *= k;
    imu_opts.noise.gyro_random_walk *= k;
    imu_opts.noise.accel_noise_density *= k;
    imu_opts.noise.accel_random_walk *= k;
    imu_opts.initial_bias_gyro += draw.gyro_bias;
    imu_opts.initial_bias_accel += draw.accel_bias;
    imu_opts.use_sensor_matrices = true;
    imu_opts.gyro_matrix = draw.GyroMatrix();
    imu_opts.accel_matrix = draw.AccelMatrix();
  }
  ImuSynthOutput imu;
  {
    const auto t0 = Clock::now();
    NV_ASSIGN_OR_RETURN(imu, SynthesizeImu(spline, t_origin_ns, begin_ns, end_ns, imu_opts));
    if (realism) {
      // The sensor's output resolution, then the stamps the host sees.
      QuantizeImu(o.realism.imu.gyro_lsb, o.realism.imu.accel_lsb, &imu.imu);
      std::vector<int64_t> t(imu.imu.size());
      for (size_t i = 0; i < t.size(); ++i) t[i] = imu.imu[i].t_ns;
      t = JitterStamps(t, o.realism.imu.imu_jitter_us * 1e-6, draw.imu_jitter_seed);
      for (size_t i = 0; i < t.size(); ++i) imu.imu[i].t_ns = t[i];
    }
    summary.seconds_imu = SecondsSince(t0);
  }
  summary.num_imu = static_cast<int>(imu.imu.size());
  summary.t_first_imu_ns = imu.imu.front().t_ns;
  summary.t_last_imu_ns = imu.imu.back().t_ns;

  // The noise actually simulated (what the Kalibr YAML states; with realism
  // the truth's, while the user's file keeps the Kalibr figures).
  ImuNoise simulated = imu_opts.noise;
  simulated.rate_hz = o.imu_rate_hz;
  if (!o.imu_white_noise) simulated.gyro_noise_density = simulated.accel_noise_density = 0.0;
  if (!o.imu_bias_walk) simulated.gyro_random_walk = simulated.accel_random_walk = 0.0;
  ImuNoise user_noise = realism ? imu_noise : simulated;
  user_noise.rate_hz = o.imu_rate_hz;

  // ---- Write IMU, ground truth, calibration -----------------------------------------
  const fs::path mav0 = out / "mav0";
  NV_RETURN_IF_ERROR(WriteAslImuCsv((mav0 / "imu0" / "data.csv").string(), imu.imu));
  NV_RETURN_IF_ERROR(
      WriteText(mav0 / "imu0" / "sensor.yaml", ImuSensorYaml(user_noise, o.imu_rate_hz)));
  NV_RETURN_IF_ERROR(WriteAslGroundTruthCsv(
      (mav0 / "state_groundtruth_estimate0" / "data.csv").string(), imu.groundtruth));
  NV_RETURN_IF_ERROR(
      WriteText(mav0 / "state_groundtruth_estimate0" / "sensor.yaml", GroundTruthSensorYaml()));
  NV_RETURN_IF_ERROR(WriteKalibrCamchain((out / "kalibr_imucam_chain.yaml").string(), user_calib));
  NV_RETURN_IF_ERROR(WriteKalibrImu((out / "kalibr_imu_chain.yaml").string(), user_noise, "/imu0"));
  NV_RETURN_IF_ERROR(
      WriteText(mav0 / "cam0" / "sensor.yaml", CameraSensorYaml(user_calib, o.cam_rate_hz)));
  const fs::path truth_dir = out / "truth";
  if (realism) {
    NV_RETURN_IF_ERROR(
        WriteKalibrCamchain((truth_dir / "kalibr_imucam_chain.yaml").string(), calib));
    NV_RETURN_IF_ERROR(
        WriteKalibrImu((truth_dir / "kalibr_imu_chain.yaml").string(), simulated, "/imu0"));
    NV_RETURN_IF_ERROR(WriteText(truth_dir / "realism.yaml", RealismYaml(o.realism, draw)));
  }

  // ---- Camera frames ---------------------------------------------------------------
  std::vector<int64_t> stamps =
      CameraStampOffsets(spline, begin_ns, end_ns, o.cam_rate_hz, calib.time_offset_s);
  if (realism) {
    // Every row's exposure window must lie on the spline.
    const double margin =
        0.5 *
        (o.realism.camera.exposure.max_exposure_ms + o.realism.camera.rolling_shutter.readout_ms) *
        1e-3;
    std::vector<int64_t> kept;
    for (const int64_t t : stamps) {
      const double t_imu = NsToSec(t + SecToNs(calib.time_offset_s));
      if (t_imu - margin >= spline.t_min() && t_imu + margin <= spline.t_max()) kept.push_back(t);
    }
    stamps = std::move(kept);
  }
  if (stamps.empty())
    return OutOfRangeError("sim: no camera frame fits in the cropped trajectory [" +
                           Num(NsToSec(begin_ns)) + ", " + Num(NsToSec(end_ns)) + "] s");
  std::vector<int64_t> stamps_abs(stamps.size());
  for (size_t i = 0; i < stamps.size(); ++i) stamps_abs[i] = t_origin_ns + stamps[i];
  // The stamps written (and the frames' file names): jittered with realism.
  if (realism)
    stamps_abs = JitterStamps(stamps_abs, o.realism.imu.cam_jitter_us * 1e-6, draw.cam_jitter_seed);
  summary.num_frames = static_cast<int>(stamps.size());
  summary.t_first_frame_ns = stamps_abs.front();
  summary.t_last_frame_ns = stamps_abs.back();
  const fs::path image_dir = mav0 / "cam0" / "data";
  {
    std::error_code ec;
    fs::create_directories(image_dir, ec);
    if (ec) return InternalError("cannot create " + image_dir.string() + ": " + ec.message());
  }
  NV_RETURN_IF_ERROR(WriteAslCameraCsv((mav0 / "cam0" / "data.csv").string(), stamps_abs));

  // Camera poses: the frame stamped t_cam shows the world at t_imu = t_cam + time_offset.
  const int64_t offset_ns = SecToNs(calib.time_offset_s);
  std::vector<SE3d> T_world_cams(stamps.size());
  std::vector<StampedPose> cam_poses(stamps.size());
  for (size_t i = 0; i < stamps.size(); ++i) {
    auto T_world_imu = spline.Pose(NsToSec(stamps[i] + offset_ns));
    if (!T_world_imu.ok())
      return T_world_imu.status().WithContext("sim: frame " + std::to_string(i));
    T_world_cams[i] = *T_world_imu * calib.T_imu_cam;
    cam_poses[i].t_s = NsToSec(stamps_abs[i]);
    cam_poses[i].T_world_body = T_world_cams[i];
  }
  NV_RETURN_IF_ERROR(WriteTumTrajectory((out / "cam0_poses_tum.txt").string(), cam_poses));

  const auto t_render = Clock::now();
  // One single-threaded renderer per worker: frames render in parallel and
  // each frame's bytes do not depend on which worker made it.
  const std::string renderer_config = "scene_dir: \"" + summary.scene_dir + "\"\nthreads: 1\n";
  const int threads = std::min<int>(o.num_threads, static_cast<int>(stamps.size()));
  std::vector<std::unique_ptr<PluginRenderer>> renderers;
  for (int i = 0; i < threads; ++i) {
    auto r = host.CreateRenderer(o.renderer, renderer_config);
    if (!r.ok()) return r.status().WithContext("sim: renderer '" + o.renderer + "'");
    renderers.push_back(std::move(r).value());
  }
  // Realism: the realistic camera and the auto-exposure across frames,
  // started converged on the first frame's view (pre-roll).
  struct FrameTruth {
    double t_row0_mid_s = 0.0;
    ExposureSetting setting;
    int samples = 0;
    double motion_px = 0.0;
    double mean = 0.0;
  };
  std::vector<FrameTruth> frame_truth(realism ? stamps.size() : 0);
  std::unique_ptr<RealisticCamera> rcam;
  std::unique_ptr<ExposureSchedule> schedule;
  if (realism) {
    rcam =
        std::make_unique<RealisticCamera>(o.realism, draw, calib.camera, calib.T_imu_cam, spline);
    double near0 = 0.0;
    Result<ExposureSetting> pre = InternalError("not run");
    try {
      pre = rcam->Preroll(*renderers[0], NsToSec(stamps[0] + offset_ns), &near0);
    } catch (const std::exception& e) {
      pre = InternalError(std::string("realistic camera: ") + e.what());
    }
    if (!pre.ok()) return pre.status().WithContext("sim: auto-exposure pre-roll");
    schedule = std::make_unique<ExposureSchedule>(o.realism.camera.exposure,
                                                  o.realism.camera.optics.srgb, *pre, near0);
  }
  auto realistic_frame = [&](Renderer& renderer, int i) -> Status {
    try {
      ExposureSetting setting;
      double near_depth = 0.0;
      if (!schedule->Wait(i, &setting, &near_depth))
        return UnavailableError("stopped: another frame failed");
      NV_ASSIGN_OR_RETURN(RealisticFrame f,
                          rcam->Render(renderer, NsToSec(stamps[i] + offset_ns), setting,
                                       near_depth, DeriveSeed(draw.frame_noise_seed, i)));
      schedule->Publish(i, f.mean, f.near_depth_m);
      FrameTruth& ft = frame_truth[i];
      ft.t_row0_mid_s = f.t_row0_mid_s;
      ft.setting = setting;
      ft.samples = static_cast<int>(f.plan.times.size());
      ft.motion_px = f.motion_px;
      ft.mean = f.mean;
      return WriteFrame(f.rgb, o, i, image_dir / (std::to_string(stamps_abs[i]) + ".png"));
    } catch (const std::exception& e) {
      return InternalError(std::string("realistic camera: ") + e.what());
    }
  };
  std::atomic<int> next{0};
  std::atomic<int> done{0};
  std::atomic<bool> failed{false};
  std::mutex error_mu;
  Status first_error;
  auto worker = [&](int tid) {
    Renderer& renderer = *renderers[tid];
    for (;;) {
      if (failed.load()) return;
      const int i = next.fetch_add(1);
      if (i >= static_cast<int>(stamps.size())) return;
      Status st;
      if (realism) {
        st = realistic_frame(renderer, i);
      } else {
        auto view = renderer.Render(T_world_cams[i], calib.camera);
        if (!view.ok()) {
          st = view.status();
        } else if (view->rgb.type() != CV_8UC3 || view->rgb.cols != calib.camera.width() ||
                   view->rgb.rows != calib.camera.height()) {
          st = InternalError("renderer returned a " + std::to_string(view->rgb.cols) + "x" +
                             std::to_string(view->rgb.rows) + " image of type " +
                             std::to_string(view->rgb.type()) + ", expected " +
                             std::to_string(calib.camera.width()) + "x" +
                             std::to_string(calib.camera.height()) + " RGB8");
        } else {
          st = WriteFrame(view->rgb, o, i, image_dir / (std::to_string(stamps_abs[i]) + ".png"));
        }
      }
      if (!st.ok()) {
        std::lock_guard<std::mutex> lock(error_mu);
        if (!failed.exchange(true))
          first_error = st.WithContext("sim: frame " + std::to_string(i) +
                                       " (t = " + std::to_string(stamps_abs[i]) + " ns)");
        if (schedule) schedule->Abort();
        return;
      }
      done.fetch_add(1);
    }
  };
  std::vector<std::thread> pool;
  for (int i = 0; i < threads; ++i) pool.emplace_back(worker, i);
  Progress progress(o.progress, summary.num_frames);
  while (done.load() + (failed.load() ? summary.num_frames : 0) < summary.num_frames) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    progress.Update(done.load());
  }
  for (auto& t : pool) t.join();
  if (failed.load()) return first_error;
  progress.Update(done.load(), /*final=*/true);
  summary.seconds_render = SecondsSince(t_render);

  if (realism) {
    // Per frame: the exposure window of row 0 (IMU clock), gain and readout;
    // row r's window is row 0's shifted by r * line_delay.
    std::ostringstream csv;
    const double readout_s = rcam->readout_s(), line_s = rcam->line_delay_s();
    csv << "# nerfvins-sim truth: the exposure of every frame (IMU clock = ground-truth clock).\n"
        << "# Row r (0 = top) of the frame is exposed over [exposure_start_ns, exposure_end_ns]"
           " + r * line_delay_ns;\n"
        << "# its capture (mid-exposure) time is t_row0_mid_ns + r * line_delay_ns. The centre"
           " row is mid-exposure at\n"
        << "# the nominal stamp + timeshift_cam_imu (truth/kalibr_imucam_chain.yaml); t_cam_ns is"
           " the stamp written\n"
        << "# (mav0/cam0/data.csv, with jitter). samples = renders integrated over the exposure;"
           " mean_level = AE metering.\n"
        << "#t_cam_ns,t_row0_mid_ns,exposure_start_ns,exposure_end_ns,exposure_s,gain,readout_ns,"
           "line_delay_ns,t_row_last_mid_ns,samples,motion_px,mean_level\n";
    summary.min_exposure_s = summary.min_gain = 1e300;
    for (size_t i = 0; i < frame_truth.size(); ++i) {
      const FrameTruth& f = frame_truth[i];
      const double T = f.setting.exposure_s;
      const int64_t row0 = t_origin_ns + static_cast<int64_t>(std::llround(f.t_row0_mid_s * 1e9));
      const int64_t half = static_cast<int64_t>(std::llround(0.5 * T * 1e9));
      csv << stamps_abs[i] << "," << row0 << "," << row0 - half << "," << row0 + half << ","
          << G17(T) << "," << G17(f.setting.gain) << ","
          << static_cast<int64_t>(std::llround(readout_s * 1e9)) << "," << G17(line_s * 1e9) << ","
          << row0 + static_cast<int64_t>(std::llround(readout_s * 1e9)) << "," << f.samples << ","
          << G17(f.motion_px) << "," << G17(f.mean) << "\n";
      summary.num_renders += f.samples;
      summary.min_exposure_s = std::min(summary.min_exposure_s, T);
      summary.max_exposure_s = std::max(summary.max_exposure_s, T);
      summary.min_gain = std::min(summary.min_gain, f.setting.gain);
      summary.max_gain = std::max(summary.max_gain, f.setting.gain);
    }
    NV_RETURN_IF_ERROR(WriteText(truth_dir / "frames.csv", csv.str()));
  }

  // ---- Summary (deterministic: no wall times) ---------------------------------------
  {
    std::ostringstream y;
    y << "# nerfvins-sim run (deterministic: same options => same file)\n"
      << "trajectory: \"" << o.trajectory_path << "\"\n"
      << "cam_calib: \"" << cam_path << "\"\n"
      << "imu_calib: \"" << imu_path << "\"\n"
      << "scene: " << SceneVariantName(o.scene) << "\n"
      << "seed: " << o.seed << "\n"
      << "start_s: " << G17(o.start_s) << "\n"
      << "duration_s: " << G17(o.duration_s) << "\n"
      << "imu_rate_hz: " << G17(o.imu_rate_hz) << "\n"
      << "cam_rate_hz: " << G17(o.cam_rate_hz) << "\n"
      << "resolution: [" << o.width << ", " << o.height << "]\n"
      << "gray: " << (o.gray ? "true" : "false") << "\n"
      << "image_noise_sigma: " << G17(o.image_noise_sigma) << "\n"
      << "imu_white_noise: " << (o.imu_white_noise ? "true" : "false") << "\n"
      << "imu_bias_walk: " << (o.imu_bias_walk ? "true" : "false") << "\n"
      << "initial_bias_gyro: [" << G17(o.initial_bias_gyro.x()) << ", "
      << G17(o.initial_bias_gyro.y()) << ", " << G17(o.initial_bias_gyro.z()) << "]\n"
      << "initial_bias_accel: [" << G17(o.initial_bias_accel.x()) << ", "
      << G17(o.initial_bias_accel.y()) << ", " << G17(o.initial_bias_accel.z()) << "]\n"
      << "t_origin_ns: " << t_origin_ns << "\n"
      << "num_imu: " << summary.num_imu << "\n"
      << "num_frames: " << summary.num_frames << "\n"
      << "spline:\n"
      << "  representation: cumulative cubic B-spline on SO(3) x R^3\n"
      << "  knot_spacing_s: " << G17(summary.fit.knot_spacing_s) << "\n"
      << "  num_control_points: " << summary.fit.num_control_points << "\n"
      << "  fit_rms_position_m: " << G17(summary.fit.rms_position_m) << "\n"
      << "  fit_max_position_m: " << G17(summary.fit.max_position_m) << "\n"
      << "  fit_rms_rotation_deg: " << G17(summary.fit.rms_rotation_deg) << "\n"
      << "  fit_max_rotation_deg: " << G17(summary.fit.max_rotation_deg) << "\n";
    // Keys added with realism / lighting (absent from a clean, flat run, whose
    // summary stays what it always was).
    if (o.lighting != SceneLighting::kFlat)
      y << "lighting: " << SceneLightingName(o.lighting) << "\n";
    if (realism)
      y << "realism: " << o.realism.preset << "\n"
        << "realism_config: \"" << o.realism_config_path << "\"\n"
        << "realism_truth: truth/realism.yaml\n"
        << "num_renders: " << summary.num_renders << "\n";
    NV_RETURN_IF_ERROR(WriteText(out / "sim_summary.yaml", y.str()));
  }
  summary.seconds_total = SecondsSince(t_start);
  return summary;
}

}  // namespace nerfvins::sim
