#include "server/estimator/estimator.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <ctime>
#include <map>
#include <sstream>

#include "server/estimator/frontend/klt_tracker.h"
#include "server/estimator/measurement.h"
#include "server/estimator/propagator.h"
#include "server/sensor/initial_state.h"

namespace nerfvins::estimator {
namespace {

using Clock = std::chrono::steady_clock;

double ThreadCpuMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

}  // namespace

Stopwatch::Stopwatch() : wall_(Clock::now()), cpu_ms_(ThreadCpuMs()) {}
double Stopwatch::WallMs() const {
  return std::chrono::duration<double, std::milli>(Clock::now() - wall_).count();
}
double Stopwatch::CpuMs() const { return ThreadCpuMs() - cpu_ms_; }
void Stopwatch::Record(double StageTimes::*field, StageTimings* t) const {
  t->wall_ms.*field = WallMs();
  t->cpu_ms.*field = CpuMs();
}

namespace {

ImuNoise ScaledNoise(const ImuNoise& n, const PropagatorOptions& o) {
  ImuNoise s = n;
  s.gyro_noise_density *= o.gyro_noise_multiplier;
  s.accel_noise_density *= o.accel_noise_multiplier;
  s.gyro_random_walk *= o.gyro_walk_multiplier;
  s.accel_random_walk *= o.accel_walk_multiplier;
  return s;
}

LinearizationOptions MakeLin(const StateOptions& o, double sigma_px, double drift_px,
                             const Camera& cam) {
  LinearizationOptions lin;
  auto mode = ParseJacobianMode(o.measurement_jacobians);
  lin.mode = mode.ok() ? *mode : JacobianMode::kObservabilityConstrained;
  lin.sigma = Vec2(sigma_px / cam.fx(), sigma_px / cam.fy());
  lin.drift_sigma = Vec2(drift_px / cam.fx(), drift_px / cam.fy());
  return lin;
}

std::string VecText(const Vec3& v) {
  std::ostringstream os;
  os << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return os.str();
}

}  // namespace

const char* TrackingStateName(TrackingState s) {
  switch (s) {
    case TrackingState::kInitializing:
      return "initializing";
    case TrackingState::kTracking:
      return "tracking";
    case TrackingState::kLost:
      return "lost";
  }
  return "unknown";
}

Estimator::Estimator(const EstimatorOptions& options, const CameraCalibration& calib,
                     const ImuNoise& noise, std::unique_ptr<Tracker> tracker)
    : options_(options),
      calib_(calib),
      noise_(ScaledNoise(noise, options.propagator)),
      tracker_(std::move(tracker)),
      initializer_(options.initializer, noise_),
      msckf_(options.msckf, MakeLin(options.state, options.msckf.pixel_sigma,
                                    options.msckf.pixel_drift_sigma, calib.camera)),
      slam_(options.slam, MakeLin(options.state, options.slam.pixel_sigma, 0.0, calib.camera),
            options.msckf.triangulation),
      zupt_(options.zupt, noise_, options.propagator.gravity),
      chi2_(0.95) {
  database_ = tracker_ ? tracker_->database() : std::make_shared<FeatureDatabase>();
  if (!database_) database_ = std::make_shared<FeatureDatabase>();
}

Result<std::unique_ptr<Estimator>> Estimator::Create(const EstimatorOptions& options,
                                                     const CameraCalibration& calibration,
                                                     const ImuNoise& noise) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (calibration.camera.width() <= 0 || calibration.camera.height() <= 0) {
    return InvalidArgumentError("calibration: camera has no size (" +
                                std::to_string(calibration.camera.width()) + "x" +
                                std::to_string(calibration.camera.height()) + ")");
  }
  NV_ASSIGN_OR_RETURN(std::unique_ptr<KltTracker> klt,
                      KltTracker::Create(calibration.camera, options.tracker));
  return Create(options, calibration, noise, std::unique_ptr<Tracker>(std::move(klt)));
}

Result<std::unique_ptr<Estimator>> Estimator::Create(const EstimatorOptions& options,
                                                     const CameraCalibration& calibration,
                                                     const ImuNoise& noise,
                                                     std::unique_ptr<Tracker> tracker) {
  NV_RETURN_IF_ERROR(options.Validate());
  const Camera& cam = calibration.camera;
  if (!(cam.fx() > 0) || !(cam.fy() > 0) || !std::isfinite(cam.fx()) || !std::isfinite(cam.fy())) {
    return InvalidArgumentError("calibration: camera focal lengths must be positive and finite");
  }
  if (!calibration.T_imu_cam.matrix().allFinite() || !std::isfinite(calibration.time_offset_s)) {
    return InvalidArgumentError("calibration: T_imu_cam / time offset are not finite");
  }
  const std::pair<const char*, double> densities[] = {
      {"gyroscope_noise_density", noise.gyro_noise_density},
      {"accelerometer_noise_density", noise.accel_noise_density},
      {"gyroscope_random_walk", noise.gyro_random_walk},
      {"accelerometer_random_walk", noise.accel_random_walk}};
  for (const auto& [name, v] : densities) {
    if (!(v > 0) || !std::isfinite(v)) {
      std::ostringstream os;
      os << "imu noise: " << name << " must be > 0 and finite, got " << v;
      return InvalidArgumentError(os.str());
    }
  }
  return std::unique_ptr<Estimator>(new Estimator(options, calibration, noise, std::move(tracker)));
}

void Estimator::ResetFilter(const std::string& /*why*/) {
  const int64_t epoch = state_.epoch_ns;
  state_ = State();
  state_.epoch_ns = epoch;
  initialized_ = false;
  tracking_ = TrackingState::kInitializing;
  pending_fixed_.clear();
  moved_ = false;
  database_->Clear();
}

void Estimator::Reset() {
  ResetFilter("reset by the caller");
  imu_.clear();
  have_epoch_ = false;
  last_image_t_ns_.reset();
  last_uv_.clear();
}

Status Estimator::AddImu(const ImuSample& s) {
  if (!s.gyro.allFinite() || !s.accel.allFinite()) {
    return InvalidArgumentError("imu sample at " + std::to_string(s.t_ns) +
                                " ns is not finite: gyro " + VecText(s.gyro) + ", accel " +
                                VecText(s.accel));
  }
  if (!imu_.empty()) {
    const int64_t prev = imu_.back().t_ns;
    if (s.t_ns == prev) {
      return InvalidArgumentError("imu stamp " + std::to_string(s.t_ns) +
                                  " ns duplicates the previous imu stamp " + std::to_string(prev) +
                                  " ns");
    }
    if (s.t_ns < prev) {
      return InvalidArgumentError("imu stamp " + std::to_string(s.t_ns) +
                                  " ns is before the previous imu stamp " + std::to_string(prev) +
                                  " ns");
    }
    const double gap = static_cast<double>(s.t_ns - prev) * 1e-9;
    if (gap > options_.propagator.max_imu_gap_s) {
      std::ostringstream os;
      os << "imu gap of " << gap << " s between stamps " << prev << " ns and " << s.t_ns
         << " ns exceeds propagator.max_imu_gap_s = " << options_.propagator.max_imu_gap_s
         << " s; the estimator was reset and re-initializes";
      ResetFilter(os.str());
      imu_.clear();
      imu_.push_back(s);
      return DataLossError(os.str());
    }
  }
  if (!have_epoch_) {
    if (!initialized_) state_.epoch_ns = s.t_ns;
    have_epoch_ = true;
  }
  imu_.push_back(s);
  if (!initialized_) PruneImu();
  return Status::Ok();
}

void Estimator::PruneImu() {
  if (imu_.size() < 2) return;
  int64_t keep_from;
  if (initialized_) {
    // One sample at or before the state time is needed for interpolation.
    const int64_t t_state =
        state_.epoch_ns + static_cast<int64_t>(std::llround(state_.t_imu_s * 1e9));
    keep_from = t_state - 200'000'000;
  } else {
    const double w =
        options_.initializer.window_s * (options_.initializer.require_jerk ? 2.0 : 1.0);
    keep_from = imu_.back().t_ns - static_cast<int64_t>((w + 0.5) * 1e9);
  }
  while (imu_.size() > 2 && imu_[1].t_ns <= keep_from) imu_.pop_front();
}

Status Estimator::CheckImageStamp(int64_t t_ns) const {
  if (last_image_t_ns_ && t_ns <= *last_image_t_ns_) {
    return InvalidArgumentError("image stamp " + std::to_string(t_ns) + " ns is " +
                                (t_ns == *last_image_t_ns_ ? "equal to" : "before") +
                                " the previous image stamp " + std::to_string(*last_image_t_ns_) +
                                " ns");
  }
  return Status::Ok();
}

Result<EstimatorOutput> Estimator::AddImage(int64_t t_ns, const cv::Mat& image) {
  NV_ASSIGN_OR_RETURN(const ImageReport report, ProcessImage(t_ns, image));
  return Output(report);
}

Result<ImageReport> Estimator::ProcessImage(int64_t t_ns, const cv::Mat& image) {
  const Stopwatch t0;
  NV_RETURN_IF_ERROR(CheckImageStamp(t_ns));
  if (!tracker_) {
    return FailedPreconditionError("estimator has no front end; use AddFeatureObservations");
  }
  // The image itself (empty, type, size against the camera) is checked once,
  // by the front end, before it changes anything.
  // Rotation prior for the tracker: the gyro (bias-corrected with the
  // current estimate) integrated from the previous image to this one,
  //   R_cam(k+1)_cam(k) = R_imu_cam^T dR^T R_imu_cam,  dR = R_imu(k)_imu(k+1).
  if (last_image_t_ns_ && options_.tracker_rotation_prior) {
    const double td = initialized_ ? state_.time_offset_s : calib_.time_offset_s;
    const double t0 = state_.ToSec(*last_image_t_ns_) + td;
    const double t1 = state_.ToSec(t_ns) + td;
    auto knots =
        SelectImuKnots(imu_, state_.epoch_ns, t0, t1, options_.propagator.max_imu_extrapolation_s);
    if (knots.ok()) {
      ImuState x;
      if (initialized_) x.bias_gyro = state_.imu.bias_gyro;
      const Mat3 dR = PropagateMean(x, *knots, options_.propagator.gravity).R_world_imu;
      const Mat3 R_ic = calib_.T_imu_cam.R();
      tracker_->SetPredictedRotation(R_ic.transpose() * dR.transpose() * R_ic);
    }
  }
  NV_ASSIGN_OR_RETURN(const TrackerStats tstats, tracker_->Track(t_ns, image));
  StageTimings tracking;
  t0.Record(&StageTimes::tracking, &tracking);
  std::unordered_map<FeatureId, Vec2> uv;
  for (const ActiveFeature& f : tracker_->ActiveFeatures()) uv[f.id] = f.uv;
  (void)tstats;
  return ProcessFrame(t_ns, tracking, t0, std::move(uv));
}

EstimatorOutput Estimator::Output(const ImageReport& report) const {
  EstimatorOutput out;
  out.features = report.features;
  out.timings = report.timings;
  out.zupt = report.zupt;
  out.message = report.message;
  FillOutput(report.t_ns, &out);
  return out;
}

Result<EstimatorOutput> Estimator::AddFeatureObservations(
    int64_t t_ns, const std::vector<FeatureMeasurement>& obs) {
  const Stopwatch t0;
  NV_RETURN_IF_ERROR(CheckImageStamp(t_ns));
  std::vector<std::pair<FeatureId, FeatureObservation>> batch;
  batch.reserve(obs.size());
  for (const FeatureMeasurement& m : obs) {
    if (!m.xy.allFinite() || !m.uv.allFinite()) {
      return InvalidArgumentError("feature " + std::to_string(m.id) + " at " +
                                  std::to_string(t_ns) + " ns has a non-finite coordinate");
    }
    FeatureObservation o;
    o.t_ns = t_ns;
    o.uv = m.uv;
    o.xy = m.xy;
    batch.emplace_back(m.id, o);
  }
  database_->AddObservations(batch);
  std::unordered_map<FeatureId, Vec2> uv;
  for (const FeatureMeasurement& m : obs) uv[m.id] = m.uv;
  NV_ASSIGN_OR_RETURN(const ImageReport report,
                      ProcessFrame(t_ns, StageTimings(), t0, std::move(uv)));
  return Output(report);
}

double Estimator::MedianDisparity(std::unordered_map<FeatureId, Vec2> now) {
  std::vector<double> d;
  for (const auto& [id, uv] : now) {
    auto it = last_uv_.find(id);
    if (it != last_uv_.end()) d.push_back((uv - it->second).norm());
  }
  last_uv_ = std::move(now);
  if (d.empty()) return -1.0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2];
}

Status Estimator::StartFromInitialState(const InitialState& init) {
  state_.R_imu_cam = calib_.T_imu_cam.R();
  state_.p_imu_cam = calib_.T_imu_cam.p();
  state_.time_offset_s = calib_.time_offset_s;
  Mat6 P_ext = Mat6::Zero();
  P_ext.topLeftCorner<3, 3>().diagonal().setConstant(
      std::pow(options_.state.sigma_extrinsic_rotation_rad, 2));
  P_ext.bottomRightCorner<3, 3>().diagonal().setConstant(
      std::pow(options_.state.sigma_extrinsic_translation_m, 2));
  NV_RETURN_IF_ERROR(state_.Reset(
      init.x, state_.ToSec(init.t_ns), init.P, options_.state.calibrate_extrinsics, P_ext,
      options_.state.calibrate_time_offset, std::pow(options_.state.sigma_time_offset_s, 2)));
  initialized_ = true;
  tracking_ = TrackingState::kTracking;
  moved_ = false;
  pending_fixed_.clear();
  return Status::Ok();
}

Status Estimator::InitializeFromState(int64_t t_imu_ns, const ImuState& x, const Mat15* P) {
  if (!x.R_world_imu.allFinite() || !x.p_world_imu.allFinite() || !x.v_world_imu.allFinite() ||
      !x.bias_gyro.allFinite() || !x.bias_accel.allFinite()) {
    return InvalidArgumentError("initial state is not finite");
  }
  if (std::fabs(x.R_world_imu.determinant() - 1.0) > 1e-6 ||
      (x.R_world_imu.transpose() * x.R_world_imu - Mat3::Identity()).norm() > 1e-6) {
    return InvalidArgumentError("initial orientation is not a rotation matrix");
  }
  InitialState init;
  init.t_ns = t_imu_ns;
  init.x = x;
  init.x.R_world_imu = Reorthonormalize(x.R_world_imu);
  if (P) {
    if (!P->allFinite()) return InvalidArgumentError("initial covariance is not finite");
    Eigen::LLT<Mat15> llt(0.5 * (*P + P->transpose()));
    if (llt.info() != Eigen::Success) {
      return InvalidArgumentError("initial covariance is not positive definite");
    }
    init.P = *P;
  } else {
    // Roll/pitch/yaw sigmas refer to world axes: P_theta = R^T diag R.
    init.P = InitialStateCovariance(init.x.R_world_imu, InitialSigmasOf(options_.initializer));
  }
  if (!have_epoch_) {
    state_.epoch_ns = t_imu_ns;
    have_epoch_ = true;
  }
  return StartFromInitialState(init);
}

Status Estimator::AugmentClone(int64_t t_cam_ns, const Vec3& omega_imu) {
  std::vector<VarJacobian> J;
  MatrixXd Ji = MatrixXd::Zero(6, 15);
  Ji.block<3, 3>(0, 0).setIdentity();
  Ji.block<3, 3>(3, 3).setIdentity();
  J.push_back({VarType::kImu, 0, Ji});
  if (state_.Find(VarType::kTimeOffset)) {
    // The clone is the pose at t_cam + t_d: dtheta += w dt_d, dp += v dt_d.
    MatrixXd Jt(6, 1);
    Jt << omega_imu, state_.imu.v_world_imu;
    J.push_back({VarType::kTimeOffset, 0, Jt});
  }
  NV_RETURN_IF_ERROR(state_.AddVariable(VarType::kClone, t_cam_ns, 6, J, MatrixXd::Zero(6, 6)));
  Clone c;
  c.t_cam_ns = t_cam_ns;
  c.t_imu_s = state_.t_imu_s;
  c.R_world_imu = state_.imu.R_world_imu;
  c.p_world_imu = state_.imu.p_world_imu;
  c.R_world_imu_fej = state_.imu.R_world_imu;
  c.p_world_imu_fej = state_.imu.p_world_imu;
  c.omega_imu = omega_imu;
  c.v_world_imu = state_.imu.v_world_imu;
  state_.clones[t_cam_ns] = c;
  return Status::Ok();
}

Status Estimator::MarginalizeOldestClone(SlamStats* slam_stats) {
  if (static_cast<int>(state_.clones.size()) <= options_.state.max_clones) return Status::Ok();
  const int64_t t_old = state_.clones.begin()->first;
  const int64_t t_new = state_.clones.rbegin()->first;
  NV_RETURN_IF_ERROR(slam_.Reanchor(&state_, t_old, t_new, slam_stats));
  NV_RETURN_IF_ERROR(state_.RemoveVariable(VarType::kClone, t_old));
  state_.clones.erase(t_old);
  database_->RemoveObservationsAt(t_old);
  database_->RemoveObservationsBefore(state_.clones.begin()->first);
  return Status::Ok();
}

void Estimator::FillOutput(int64_t t_ns, EstimatorOutput* out) const {
  out->t_ns = t_ns;
  out->tracking = tracking_;
  if (!initialized_) return;
  out->T_world_imu = SE3d(state_.imu.R_world_imu, state_.imu.p_world_imu);
  out->v_world_imu = state_.imu.v_world_imu;
  out->bias_gyro = state_.imu.bias_gyro;
  out->bias_accel = state_.imu.bias_accel;
  out->pose_covariance = state_.P().topLeftCorner<6, 6>();
  out->time_offset_s = state_.time_offset_s;
  out->features.slam = static_cast<int>(state_.slam.size());
  out->features.clones = static_cast<int>(state_.clones.size());
}

Result<ImageReport> Estimator::ProcessFrame(int64_t t_cam, const StageTimings& tracking,
                                            const Stopwatch& t_start,
                                            std::unordered_map<FeatureId, Vec2> uv) {
  ImageReport out;
  out.t_ns = t_cam;
  out.timings = tracking;
  last_image_t_ns_ = t_cam;
  const int num_tracked = static_cast<int>(uv.size());
  out.features.tracked = num_tracked;
  const double disparity = MedianDisparity(std::move(uv));

  // ---- initialization -------------------------------------------------------
  if (!initialized_) {
    const int64_t t_imu_ns = t_cam + static_cast<int64_t>(std::llround(calib_.time_offset_s * 1e9));
    std::deque<ImuSample> upto;
    for (const ImuSample& s : imu_)
      if (s.t_ns <= t_imu_ns) upto.push_back(s);
    std::string why;
    std::optional<InitialState> init = initializer_.TryInitialize(upto, &why);
    if (!init) {
      database_->RemoveObservationsBefore(t_cam);
      out.message = why;
      t_start.Record(&StageTimes::total, &out.timings);
      return out;
    }
    NV_RETURN_IF_ERROR(StartFromInitialState(*init));
    database_->RemoveObservationsBefore(t_cam);
    out.message = "initialized";
  }

  // ---- propagation ------------------------------------------------------------
  const Stopwatch tp;
  double t_target = state_.ToSec(t_cam) + state_.time_offset_s;
  if (t_target < state_.t_imu_s) {
    if (state_.t_imu_s - t_target > 1e-6 && state_.clones.empty()) {
      // Image before the given initial state: nothing to estimate yet.
      database_->RemoveObservationsBefore(t_cam + 1);
      out.message = "image before the initial state time; skipped";
      t_start.Record(&StageTimes::total, &out.timings);
      return out;
    }
    t_target = state_.t_imu_s;
  }
  NV_ASSIGN_OR_RETURN(std::vector<ImuKnot> knots,
                      SelectImuKnots(imu_, state_.epoch_ns, state_.t_imu_s, t_target,
                                     options_.propagator.max_imu_extrapolation_s));
  const Propagation prop =
      PropagateWithCovariance(state_.imu, options_.state.fej ? &state_.imu_fej : nullptr, knots,
                              noise_, options_.propagator.gravity);
  state_.imu = prop.x;
  state_.imu_fej = prop.x;
  state_.t_imu_s = t_target;
  PropagateCovariance(prop.Phi, prop.Q, &state_.mutable_P());
  PruneImu();

  // ---- ZUPT ---------------------------------------------------------------------
  if (options_.zupt.enabled && !(options_.zupt.only_at_beginning && moved_)) {
    std::string why;
    Result<bool> z = zupt_.TryUpdate(&state_, knots, disparity, &why);
    if (!z.ok()) {
      ResetFilter(z.status().message());
      out.message = "filter reset: " + z.status().message();
      return out;
    }
    if (*z) {
      database_->RemoveObservationsAt(t_cam);
      out.zupt = true;
      tp.Record(&StageTimes::propagation, &out.timings);
      tracking_ = num_tracked < options_.state.min_tracked_features ? TrackingState::kLost
                                                                    : TrackingState::kTracking;
      t_start.Record(&StageTimes::total, &out.timings);
      return out;
    }
    moved_ = true;
  }
  Status st = AugmentClone(t_cam, prop.omega_end);
  tp.Record(&StageTimes::propagation, &out.timings);
  if (!st.ok()) return st;

  auto fail = [&](const Status& s) -> Result<ImageReport> {
    ResetFilter(s.message());
    out.message = "filter reset after a numerical failure: " + s.message();
    t_start.Record(&StageTimes::total, &out.timings);
    return out;
  };

  // ---- MSCKF ----------------------------------------------------------------------
  const Stopwatch tm;
  std::vector<FeatureTrack> msckf_tracks = database_->TakeLostTracks(t_cam, true);
  std::vector<FeatureTrack> slam_candidates;
  const bool window_full = static_cast<int>(state_.clones.size()) > options_.state.max_clones;
  if (window_full) {
    const int64_t t_marg = state_.clones.begin()->first;
    int room = options_.slam.max_features - static_cast<int>(state_.slam.size());
    for (FeatureTrack& t : database_->TracksObservedAt(t_marg, true)) {
      int n_clone = 0;
      for (const FeatureObservation& o : t.observations)
        if (state_.clones.count(o.t_ns)) ++n_clone;
      const bool seen_now = !t.observations.empty() && t.observations.back().t_ns == t_cam;
      if (room > 0 && seen_now && n_clone >= options_.state.max_clones) {
        slam_candidates.push_back(std::move(t));
        --room;
      } else {
        msckf_tracks.push_back(std::move(t));
      }
    }
  }
  MsckfStats mstats;
  st = msckf_.Update(&state_, msckf_tracks, &pending_fixed_, &mstats);
  for (const FeatureTrack& t : msckf_tracks) pending_fixed_.erase(t.id);
  tm.Record(&StageTimes::msckf, &out.timings);
  if (!st.ok()) return fail(st);

  // ---- SLAM -------------------------------------------------------------------------
  const Stopwatch ts;
  SlamStats sstats;
  {
    std::vector<std::pair<FeatureId, Vec2>> obs;
    std::vector<std::pair<FeatureId, FixedPoseObservation>> fixed;
    for (const auto& [id, f] : state_.slam) {
      std::optional<FeatureTrack> track = database_->Get(id);
      if (track && !track->observations.empty() && track->observations.back().t_ns == t_cam) {
        obs.emplace_back(id, track->observations.back().xy);
      }
      if (track) database_->Erase(id);
      auto it = pending_fixed_.find(id);
      if (it != pending_fixed_.end()) {
        for (const FixedPoseObservation& v : it->second) fixed.emplace_back(id, v);
        pending_fixed_.erase(it);
      }
    }
    slam_.AddDriftNoise(&state_, Vec2(calib_.camera.fx(), calib_.camera.fy()));
    st = slam_.Update(&state_, t_cam, obs, &sstats);
    if (st.ok() && !fixed.empty()) st = slam_.UpdateFixed(&state_, fixed, &sstats);
    if (!st.ok()) return fail(st);
    std::vector<FeatureId> initialized;
    st = slam_.Initialize(&state_, slam_candidates, &pending_fixed_, &initialized, &sstats);
    if (!st.ok()) return fail(st);
    for (const FeatureTrack& t : slam_candidates) pending_fixed_.erase(t.id);
    // Candidates that did not become SLAM features still serve the MSCKF.
    std::vector<FeatureTrack> leftover;
    for (FeatureTrack& t : slam_candidates)
      if (!state_.slam.count(t.id)) leftover.push_back(std::move(t));
    if (!leftover.empty()) {
      st = msckf_.Update(&state_, leftover, nullptr, &mstats);
      if (!st.ok()) return fail(st);
    }
    st = slam_.RemoveLost(&state_, t_cam, &sstats);
    if (!st.ok()) return fail(st);
  }
  ts.Record(&StageTimes::slam, &out.timings);

  // ---- marginalization ------------------------------------------------------------
  const Stopwatch tg;
  st = MarginalizeOldestClone(&sstats);
  if (!st.ok()) return fail(st);
  // Views whose track is gone and that are not SLAM features cannot be used.
  for (auto it = pending_fixed_.begin(); it != pending_fixed_.end();) {
    if (!state_.slam.count(it->first) && !database_->Get(it->first)) {
      it = pending_fixed_.erase(it);
    } else {
      ++it;
    }
  }
  tg.Record(&StageTimes::marginalization, &out.timings);

  if (!state_.IsFinite()) return fail(InternalError("state is not finite"));
  tracking_ = num_tracked < options_.state.min_tracked_features ? TrackingState::kLost
                                                                : TrackingState::kTracking;
  out.features.msckf_candidates = mstats.candidates;
  out.features.msckf_used = mstats.used;
  out.features.msckf_rows = mstats.rows;
  out.features.chi2_rejected = mstats.chi2_rejected + sstats.rejected;
  out.features.map_views_rejected = mstats.fixed_views_rejected;
  out.features.slam_updated = sstats.updated;
  out.features.slam_initialized = sstats.initialized;
  t_start.Record(&StageTimes::total, &out.timings);
  return out;
}

Result<PredictedPose> Estimator::PredictAt(int64_t t_ns) const {
  if (!initialized_) return FailedPreconditionError("PredictAt: the estimator is not initialized");
  const double t = state_.ToSec(t_ns);
  if (t < state_.t_imu_s - 1e-9) {
    return InvalidArgumentError("PredictAt: time " + std::to_string(t_ns) +
                                " ns is before the state time");
  }
  NV_ASSIGN_OR_RETURN(std::vector<ImuKnot> knots,
                      SelectImuKnots(imu_, state_.epoch_ns, state_.t_imu_s, t,
                                     options_.propagator.max_imu_extrapolation_s));
  const ImuState x = PropagateMean(state_.imu, knots, options_.propagator.gravity);
  PredictedPose p;
  p.t_ns = t_ns;
  p.T_world_imu = SE3d(x.R_world_imu, x.p_world_imu);
  p.v_world_imu = x.v_world_imu;
  return p;
}

Result<SE3d> Estimator::CloneCameraPose(int64_t clone_t_ns) const {
  auto it = state_.clones.find(clone_t_ns);
  if (it == state_.clones.end()) {
    return NotFoundError("no clone at " + std::to_string(clone_t_ns) + " ns in the window");
  }
  return ::nerfvins::estimator::CloneCameraPose(state_, it->second);
}

std::vector<int64_t> Estimator::CloneStamps() const {
  std::vector<int64_t> t;
  for (const auto& [k, c] : state_.clones) t.push_back(k);
  return t;
}

Status Estimator::EnableMapUpdate(const MapUpdateOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  map_updater_.emplace(options, calib_.camera);
  return Status::Ok();
}

Result<MapUpdateReport> Estimator::ApplyMapObservations(
    const MapObservations& obs, const std::vector<ActiveFeature>& tracks_at_clone) {
  if (!map_updater_) {
    return FailedPreconditionError("map update: not enabled (Estimator::EnableMapUpdate)");
  }
  if (!obs.T_world_rendered.matrix().allFinite()) {
    return InvalidArgumentError("map update: the rendered pose is not finite");
  }
  const Camera& cam_r = obs.rendered_camera;
  if (cam_r.width() <= 0 || cam_r.height() <= 0 || !(cam_r.fx() > 0) || !(cam_r.fy() > 0) ||
      !std::isfinite(cam_r.fx()) || !std::isfinite(cam_r.fy())) {
    return InvalidArgumentError(
        "map update: the rendered camera has no size or no positive, finite focal length");
  }
  if (!initialized_) return FailedPreconditionError("map update: the estimator is not initialized");
  if (!state_.clones.count(obs.clone_t_ns)) {
    return NotFoundError("map update: no clone at " + std::to_string(obs.clone_t_ns) +
                         " ns in the window");
  }
  // Model's measurements are finite with positive definite covariances by
  // construction (finite pose and coordinates, a positive pixel sigma and
  // focal length): they skip Validate.
  return FuseMapMeasurements(obs.clone_t_ns, map_updater_->Model(obs, tracks_at_clone));
}

Result<MapUpdateReport> Estimator::ApplyMapMeasurements(int64_t clone_t_ns,
                                                        const MapMeasurements& m) {
  if (!initialized_) return FailedPreconditionError("map update: the estimator is not initialized");
  if (!state_.clones.count(clone_t_ns)) {
    return NotFoundError("map update: no clone at " + std::to_string(clone_t_ns) +
                         " ns in the window");
  }
  NV_RETURN_IF_ERROR(MapUpdater::Validate(m));
  return FuseMapMeasurements(clone_t_ns, m);
}

MapUpdateReport Estimator::FuseMapMeasurements(int64_t clone_t_ns, const MapMeasurements& m) {
  MapUpdateReport rep;
  rep.moved_onto_track = m.moved_onto_track;
  if (!m.bearings.empty()) {
    Status s = MapUpdater::UpdateBearings(&state_, clone_t_ns, m.bearings, *database_, &msckf_,
                                          &slam_, &pending_fixed_, &rep);
    if (s.ok()) {
      rep.bearings_applied = true;
    } else {
      rep.message = "filter rejected the map update: " + s.ToString();
    }
  }
  if (!m.points.empty()) {
    Status s = MapUpdater::UpdatePoints(&state_, clone_t_ns, m.points, &msckf_, &rep);
    if (s.ok()) {
      rep.points_applied = true;
    } else {
      rep.message += std::string(rep.message.empty() ? "" : "; ") +
                     "filter rejected the 2D-3D update: " + s.ToString();
    }
  }
  return rep;
}

}  // namespace nerfvins::estimator
