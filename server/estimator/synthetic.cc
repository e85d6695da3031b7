#include "server/estimator/synthetic.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <random>

namespace nerfvins::estimator {
namespace {

Mat3 Rz(double a) { return ExpSO3(Vec3(0, 0, a)); }
Mat3 Ry(double a) { return ExpSO3(Vec3(0, a, 0)); }
Mat3 Rx(double a) { return ExpSO3(Vec3(a, 0, 0)); }

Mat3 Rotation(double t, double w) {
  return Rz(w * t + M_PI / 2 + 0.3 * std::sin(1.3 * t)) * Ry(0.2 * std::sin(0.9 * t)) *
         Rx(0.15 * std::sin(1.7 * t + 1.0));
}

struct Kinematics {
  Mat3 R;
  Vec3 p, v, a, w_body;
};

Kinematics Eval(const SyntheticOptions& o, double t) {
  const double r = o.radius_m, w = o.speed_mps / o.radius_m, az = o.vertical_amplitude_m;
  Kinematics k;
  k.p = Vec3(r * std::cos(w * t), r * std::sin(w * t), o.height_m + az * std::sin(2 * w * t));
  k.v = Vec3(-r * w * std::sin(w * t), r * w * std::cos(w * t), 2 * w * az * std::cos(2 * w * t));
  k.a = Vec3(-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t),
             -4 * w * w * az * std::sin(2 * w * t));
  k.R = Rotation(t, w);
  const double h = 1e-5;
  k.w_body = LogSO3(Rotation(t - h, w).transpose() * Rotation(t + h, w)) / (2 * h);
  return k;
}

// R_imu_cam: camera z along imu x, camera x along -imu y, camera y along -imu z.
SE3d DefaultImuCam() {
  Mat3 R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return SE3d(R, Vec3(0.05, 0.01, -0.02));
}

}  // namespace

GroundTruthState SyntheticTruth(const SyntheticOptions& o, double t) {
  const Kinematics k = Eval(o, t);
  GroundTruthState g;
  g.t_ns = o.t_start_ns + static_cast<int64_t>(std::llround(t * 1e9));
  g.T_world_imu = SE3d(k.R, k.p);
  g.v_world_imu = k.v;
  return g;
}

SyntheticDataset Synthesize(const SyntheticOptions& o) {
  SyntheticDataset d;
  d.options = o;
  d.noise = o.noise;
  d.noise.rate_hz = o.imu_rate_hz;
  auto cam = Camera::Create(o.width, o.height, o.focal_px, o.focal_px, 0.5 * (o.width - 1),
                            0.5 * (o.height - 1), DistortionModel::kNone, Vec4::Zero());
  d.calibration.camera = cam.ok() ? *cam : Camera();
  d.calibration.T_imu_cam = DefaultImuCam();
  d.calibration.time_offset_s = 0.0;

  std::mt19937_64 rng(o.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const Vec3 g(0, 0, -kGravity);

  // IMU.
  const int n_imu = static_cast<int>(std::floor(o.duration_s * o.imu_rate_hz)) + 1;
  Vec3 bg = o.initial_bias_gyro, ba = o.initial_bias_accel;
  const double sr = std::sqrt(o.imu_rate_hz);
  for (int i = 0; i < n_imu; ++i) {
    const double t = i / o.imu_rate_hz;
    const Kinematics k = Eval(o, t);
    ImuSample s;
    s.t_ns = o.t_start_ns + static_cast<int64_t>(std::llround(t * 1e9));
    s.gyro = k.w_body + bg;
    s.accel = k.R.transpose() * (k.a - g) + ba;
    if (o.imu_noise) {
      for (int a = 0; a < 3; ++a) {
        s.gyro[a] += o.noise.gyro_noise_density * sr * n01(rng);
        s.accel[a] += o.noise.accel_noise_density * sr * n01(rng);
      }
    }
    d.imu.push_back(s);
    GroundTruthState gt;
    gt.t_ns = s.t_ns;
    gt.T_world_imu = SE3d(k.R, k.p);
    gt.v_world_imu = k.v;
    gt.bias_gyro = bg;
    gt.bias_accel = ba;
    d.imu_truth.push_back(gt);
    if (o.imu_noise) {
      for (int a = 0; a < 3; ++a) {
        bg[a] += o.noise.gyro_random_walk / sr * n01(rng);
        ba[a] += o.noise.accel_random_walk / sr * n01(rng);
      }
    }
  }

  // Features.
  struct Live {
    FeatureId id;
    Vec3 p_world;
    int age, life;
  };
  std::vector<Live> live;
  FeatureId next_id = 1;
  const Camera& c = d.calibration.camera;
  const SE3d T_ic = d.calibration.T_imu_cam;
  const int n_cam = static_cast<int>(std::floor(o.duration_s * o.camera_rate_hz)) + 1;
  for (int j = 0; j < n_cam; ++j) {
    const double t = j / o.camera_rate_hz;
    const Kinematics k = Eval(o, t);
    SyntheticFrame f;
    f.t_ns = o.t_start_ns + static_cast<int64_t>(std::llround(t * 1e9));
    f.T_world_imu = SE3d(k.R, k.p);
    const SE3d T_wc = f.T_world_imu * T_ic;
    const SE3d T_cw = T_wc.inverse();
    std::vector<Live> next;
    auto observe = [&](Live& l) {
      const Vec3 pc = T_cw * l.p_world;
      if (pc.z() < 0.2) return false;
      const double u = c.fx() * pc.x() / pc.z() + c.cx();
      const double v = c.fy() * pc.y() / pc.z() + c.cy();
      if (u < 2 || v < 2 || u > c.width() - 3 || v > c.height() - 3) return false;
      const double un = u + o.pixel_sigma * n01(rng);
      const double vn = v + o.pixel_sigma * n01(rng);
      FeatureMeasurement m;
      m.id = l.id;
      m.uv = Vec2(un, vn);
      m.xy = Vec2((un - c.cx()) / c.fx(), (vn - c.cy()) / c.fy());
      f.features.push_back(m);
      return true;
    };
    for (Live& l : live) {
      if (l.age >= l.life) continue;
      if (!observe(l)) continue;
      ++l.age;
      next.push_back(l);
    }
    while (static_cast<int>(next.size()) < o.features_per_frame) {
      const double u = 5 + u01(rng) * (c.width() - 10);
      const double v = 5 + u01(rng) * (c.height() - 10);
      const double depth = o.min_depth_m + u01(rng) * (o.max_depth_m - o.min_depth_m);
      const Vec3 pc(depth * (u - c.cx()) / c.fx(), depth * (v - c.cy()) / c.fy(), depth);
      Live l;
      l.id = next_id++;
      l.p_world = T_wc * pc;
      l.age = 0;
      l.life = o.min_track_length +
               static_cast<int>(u01(rng) * (o.max_track_length - o.min_track_length + 1));
      d.landmarks[l.id] = l.p_world;
      if (!observe(l)) continue;
      l.age = 1;
      next.push_back(l);
    }
    live = std::move(next);
    d.frames.push_back(std::move(f));
  }
  return d;
}

Result<SyntheticRun> RunOnSynthetic(const SyntheticDataset& data, const EstimatorOptions& options,
                                    const Mat15& P0, uint64_t init_seed,
                                    const SyntheticFrameHook& hook) {
  NV_ASSIGN_OR_RETURN(std::unique_ptr<Estimator> est,
                      Estimator::Create(options, data.calibration, data.noise, nullptr));
  if (data.frames.empty() || data.imu.empty()) return InvalidArgumentError("empty synthetic data");
  // Truth at the first image (an IMU stamp by construction).
  const int64_t t0 = data.frames.front().t_ns;
  size_t i0 = 0;
  while (i0 < data.imu_truth.size() && data.imu_truth[i0].t_ns < t0) ++i0;
  if (i0 >= data.imu_truth.size()) return InvalidArgumentError("no truth at the first image");
  const GroundTruthState& g0 = data.imu_truth[i0];
  ImuState x;
  x.R_world_imu = g0.T_world_imu.R();
  x.p_world_imu = g0.T_world_imu.p();
  x.v_world_imu = g0.v_world_imu;
  x.bias_gyro = g0.bias_gyro;
  x.bias_accel = g0.bias_accel;
  if (P0.norm() > 0) {
    Eigen::LLT<Mat15> llt(P0);
    std::mt19937_64 rng(init_seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    Vec15 z;
    for (int k = 0; k < 15; ++k) z[k] = n01(rng);
    const Vec15 dx = llt.matrixL() * z;
    x.R_world_imu = x.R_world_imu * ExpSO3(dx.segment<3>(0));
    x.p_world_imu += dx.segment<3>(3);
    x.v_world_imu += dx.segment<3>(6);
    x.bias_gyro += dx.segment<3>(9);
    x.bias_accel += dx.segment<3>(12);
  }
  NV_RETURN_IF_ERROR(est->InitializeFromState(t0, x, P0.norm() > 0 ? &P0 : nullptr));
  SyntheticRun run;
  size_t imu_i = i0;
  size_t truth_i = i0;
  for (size_t j = 0; j < data.frames.size(); ++j) {
    const SyntheticFrame& f = data.frames[j];
    // IMU up to and including the first sample at or after the image's imu
    // time (t_cam + time offset, with 5 ms of margin for an online offset).
    const int64_t t_imu_needed =
        f.t_ns + static_cast<int64_t>(std::llround(data.calibration.time_offset_s * 1e9)) +
        (options.state.calibrate_time_offset ? 5'000'000 : 0);
    while (imu_i < data.imu.size()) {
      NV_RETURN_IF_ERROR(est->AddImu(data.imu[imu_i]));
      const bool reached = data.imu[imu_i].t_ns >= t_imu_needed;
      ++imu_i;
      if (reached) break;
    }
    NV_ASSIGN_OR_RETURN(EstimatorOutput out, est->AddFeatureObservations(f.t_ns, f.features));
    if (hook) NV_RETURN_IF_ERROR(hook(est.get(), f, j));
    if (hook) {
      // The hook may have updated the state; report the latest estimate.
      out.T_world_imu = SE3d(est->state().imu.R_world_imu, est->state().imu.p_world_imu);
      out.pose_covariance = est->state().P().topLeftCorner<6, 6>();
    }
    while (truth_i < data.imu_truth.size() && data.imu_truth[truth_i].t_ns < f.t_ns) ++truth_i;
    const GroundTruthState& g = data.imu_truth[std::min(truth_i, data.imu_truth.size() - 1)];
    const Vec3 e_theta = LogSO3(out.T_world_imu.R().transpose() * g.T_world_imu.R());
    const Vec3 e_p = g.T_world_imu.p() - out.T_world_imu.p();
    const Mat3 Pt = out.pose_covariance.topLeftCorner<3, 3>();
    const Mat3 Pp = out.pose_covariance.bottomRightCorner<3, 3>();
    run.t_s.push_back(static_cast<double>(f.t_ns - t0) * 1e-9);
    run.nees_orientation.push_back(e_theta.dot(Pt.ldlt().solve(e_theta)));
    run.nees_position.push_back(e_p.dot(Pp.ldlt().solve(e_p)));
    run.error_position_m.push_back(e_p.norm());
    run.error_orientation_rad.push_back(e_theta.norm());
    run.outputs.push_back(out);
  }
  double sp = 0, so = 0;
  for (size_t k = 0; k < run.t_s.size(); ++k) {
    sp += run.nees_position[k];
    so += run.nees_orientation[k];
  }
  run.mean_nees_position = sp / std::max<size_t>(1, run.t_s.size());
  run.mean_nees_orientation = so / std::max<size_t>(1, run.t_s.size());
  return run;
}

}  // namespace nerfvins::estimator
