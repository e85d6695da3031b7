#include "tools/run/run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "server/sensor/io.h"

namespace nerfvins::run {
namespace fs = std::filesystem;
using estimator::Estimator;
using estimator::EstimatorOptions;
using estimator::EstimatorOutput;
using estimator::TrackingState;

Result<InitMode> ParseInitMode(const std::string& name) {
  if (name == "static") return InitMode::kStatic;
  if (name == "gt") return InitMode::kGroundTruth;
  return InvalidArgumentError("unknown init mode '" + name + "' (static | gt)");
}

const char* InitModeName(InitMode mode) { return mode == InitMode::kStatic ? "static" : "gt"; }

Status RunOptions::Validate() const {
  if (dataset_dir.empty()) return InvalidArgumentError("run: --dataset is required");
  if (out_path.empty()) return InvalidArgumentError("run: --out is required");
  if (!(start_s >= 0) || !std::isfinite(start_s))
    return InvalidArgumentError("run: --start must be >= 0");
  if (!std::isfinite(duration_s)) return InvalidArgumentError("run: --duration must be finite");
  if (progress_every < 0) return InvalidArgumentError("run: progress_every must be >= 0");
  if (threads < 1) return InvalidArgumentError("run: --threads must be >= 1, got " + std::to_string(threads));
  return Status::Ok();
}

StageStats ComputeStageStats(std::vector<double> v) {
  StageStats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  const size_t i95 = std::min(n - 1, static_cast<size_t>(std::ceil(0.95 * n)) - 1);
  s.p95 = v[i95];
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / n;
  s.max = v.back();
  return s;
}

std::string RunSummary::BriefReport() const {
  std::ostringstream os;
  os << std::fixed << std::setprecision(2);
  os << "images " << num_images << ", poses " << num_poses << ", imu " << num_imu << ", lost "
     << num_lost << ", zupt " << num_zupt << ", resets " << num_resets;
  if (t_init_s >= 0) os << ", initialized after " << t_init_s << " s";
  os << "\nfeatures per image: tracked " << mean_tracked << ", msckf " << mean_msckf_used
     << ", slam " << mean_slam << "\n";
  for (const auto* table : {&stages_wall, &stages_cpu}) {
    os << (table == &stages_wall ? "wall" : "cpu ")
       << " time per image  median ms    p95 ms   mean ms    max ms\n";
    for (const char* k : {"tracking", "propagation", "msckf", "slam", "update", "marginalization",
                          "total"}) {
      auto it = table->find(k);
      if (it == table->end()) continue;
      os << "  " << std::left << std::setw(18) << k << std::right << std::setw(8)
         << it->second.median << std::setw(10) << it->second.p95 << std::setw(10)
         << it->second.mean << std::setw(10) << it->second.max << "\n";
    }
  }
  os << "wall time " << seconds_total << " s\n";
  return os.str();
}

namespace {

std::string DefaultIn(const std::string& root, const std::string& given, const char* name) {
  if (!given.empty()) return given;
  return (fs::path(root) / name).string();
}

Status WriteTimingJson(const std::string& path, const RunSummary& s) {
  nlohmann::json j;
  j["num_images"] = s.num_images;
  j["num_poses"] = s.num_poses;
  j["num_imu"] = s.num_imu;
  j["num_lost"] = s.num_lost;
  j["num_zupt"] = s.num_zupt;
  j["num_resets"] = s.num_resets;
  j["t_init_s"] = s.t_init_s;
  j["seconds_total"] = s.seconds_total;
  j["mean_tracked"] = s.mean_tracked;
  j["mean_msckf_used"] = s.mean_msckf_used;
  j["mean_slam"] = s.mean_slam;
  for (const auto& [k, v] : s.stages_wall) {
    j["stages_ms"]["wall"][k] = {{"median", v.median}, {"p95", v.p95}, {"mean", v.mean}, {"max", v.max}};
  }
  for (const auto& [k, v] : s.stages_cpu) {
    j["stages_ms"]["cpu"][k] = {{"median", v.median}, {"p95", v.p95}, {"mean", v.mean}, {"max", v.max}};
  }
  std::ofstream f(path);
  if (!f) return InvalidArgumentError(path + ": cannot open for writing");
  f << j.dump(2) << "\n";
  if (!f) return DataLossError(path + ": write failed");
  return Status::Ok();
}

}  // namespace

Result<RunSummary> RunEstimator(const RunOptions& options, std::ostream& log) {
  const auto t_start = std::chrono::steady_clock::now();
  NV_RETURN_IF_ERROR(options.Validate());
  cv::setNumThreads(options.threads);
  AslReadOptions read;
  read.read_groundtruth = true;
  NV_ASSIGN_OR_RETURN(AslDataset data, ReadAslDataset(options.dataset_dir, read));
  if (data.cam0.empty()) return InvalidArgumentError(options.dataset_dir + ": no cam0 images");
  if (data.imu.empty()) return InvalidArgumentError(options.dataset_dir + ": no IMU samples");
  const std::string calib_path =
      DefaultIn(options.dataset_dir, options.calib_path, "kalibr_imucam_chain.yaml");
  const std::string imu_path =
      DefaultIn(options.dataset_dir, options.imu_calib_path, "kalibr_imu_chain.yaml");
  NV_ASSIGN_OR_RETURN(CameraCalibration calib, ReadKalibrCamchain(calib_path));
  NV_ASSIGN_OR_RETURN(ImuNoise noise, ReadKalibrImu(imu_path));
  EstimatorOptions eopts;
  if (!options.config_path.empty()) {
    NV_ASSIGN_OR_RETURN(eopts, estimator::LoadEstimatorOptions(options.config_path));
  }
  NV_ASSIGN_OR_RETURN(std::unique_ptr<Estimator> est, Estimator::Create(eopts, calib, noise));

  const int64_t td_ns = static_cast<int64_t>(std::llround(calib.time_offset_s * 1e9));
  const int64_t t_first_cam = data.cam0.front().t_ns;
  const int64_t t_begin = t_first_cam + static_cast<int64_t>(std::llround(options.start_s * 1e9));
  const int64_t t_end = options.duration_s > 0
                            ? t_begin + static_cast<int64_t>(std::llround(options.duration_s * 1e9))
                            : std::numeric_limits<int64_t>::max();
  size_t first_img = 0;
  while (first_img < data.cam0.size() && data.cam0[first_img].t_ns < t_begin) ++first_img;
  if (first_img >= data.cam0.size()) {
    return InvalidArgumentError("run: no image at or after --start " + std::to_string(options.start_s) + " s");
  }

  // The IMU starts at the last sample at or before the initial state.
  size_t imu_i = 0;
  if (options.init == InitMode::kGroundTruth) {
    if (data.groundtruth.empty()) {
      return InvalidArgumentError(options.dataset_dir +
                                  ": --init gt needs mav0/state_groundtruth_estimate0/data.csv");
    }
    // The last ground-truth state at or before the first image's imu time
    // (the state is propagated from there to the image), else the first one
    // after it (earlier images are then skipped).
    const int64_t t0 = data.cam0[first_img].t_ns + td_ns;
    auto it = std::upper_bound(data.groundtruth.begin(), data.groundtruth.end(), t0,
                               [](int64_t t, const GroundTruthState& g) { return t < g.t_ns; });
    if (it != data.groundtruth.begin()) --it;
    const GroundTruthState& g = *it;
    while (imu_i + 1 < data.imu.size() && data.imu[imu_i + 1].t_ns <= g.t_ns) ++imu_i;
    if (data.imu[imu_i].t_ns > g.t_ns) {
      return InvalidArgumentError(options.dataset_dir + ": the IMU starts after the ground truth state");
    }
    estimator::ImuState x;
    x.R_world_imu = g.T_world_imu.R();
    x.p_world_imu = g.T_world_imu.p();
    x.v_world_imu = g.v_world_imu;
    x.bias_gyro = g.bias_gyro;
    x.bias_accel = g.bias_accel;
    NV_RETURN_IF_ERROR(est->InitializeFromState(g.t_ns, x));
  } else {
    // Static: all IMU from shortly before the first image (the detector looks back).
    const int64_t t_from = data.cam0[first_img].t_ns + td_ns -
                           static_cast<int64_t>(3.0 * eopts.initializer.window_s * 1e9);
    while (imu_i + 1 < data.imu.size() && data.imu[imu_i + 1].t_ns <= t_from) ++imu_i;
  }

  RunSummary summary;
  std::vector<StampedPose> poses;
  std::map<std::string, std::vector<double>> times_wall, times_cpu;
  double sum_tracked = 0, sum_msckf = 0, sum_slam = 0;
  bool was_initialized = est->initialized();
  const size_t total = data.cam0.size() - first_img;
  for (size_t k = first_img; k < data.cam0.size() && data.cam0[k].t_ns <= t_end; ++k) {
    const ImageRecord& rec = data.cam0[k];
    const int64_t t_imu = rec.t_ns + td_ns;
    while (imu_i < data.imu.size()) {
      const ImuSample& s = data.imu[imu_i];
      Status st = est->AddImu(s);
      if (!st.ok()) {
        if (st.code() == StatusCode::kDataLoss) {
          ++summary.num_resets;
          log << "warning: " << st.message() << "\n";
        } else {
          return st.WithContext(options.dataset_dir + ": imu0 sample " + std::to_string(imu_i));
        }
      }
      ++summary.num_imu;
      ++imu_i;
      if (s.t_ns >= t_imu) break;
    }
    const cv::Mat img = cv::imread(rec.path, cv::IMREAD_GRAYSCALE);
    if (img.empty()) return DataLossError(rec.path + ": cannot read the image");
    Result<EstimatorOutput> out = est->AddImage(rec.t_ns, img);
    if (!out.ok()) return out.status().WithContext(rec.path);
    ++summary.num_images;
    if (est->initialized() != was_initialized && !est->initialized()) ++summary.num_resets;
    was_initialized = est->initialized();
    if (out->tracking == TrackingState::kInitializing) continue;
    if (summary.t_init_s < 0) summary.t_init_s = static_cast<double>(rec.t_ns - t_first_cam) * 1e-9 - options.start_s;
    if (out->tracking == TrackingState::kLost) ++summary.num_lost;
    if (out->zupt) ++summary.num_zupt;
    StampedPose p;
    p.t_s = static_cast<double>(rec.t_ns + td_ns) * 1e-9;
    p.T_world_body = out->T_world_imu;
    p.cov_rotation = Mat3(out->pose_covariance.topLeftCorner<3, 3>());
    p.cov_position = Mat3(out->pose_covariance.bottomRightCorner<3, 3>());
    poses.push_back(p);
    for (auto [times, st] : {std::make_pair(&times_wall, &out->timings.wall_ms),
                             std::make_pair(&times_cpu, &out->timings.cpu_ms)}) {
      (*times)["tracking"].push_back(st->tracking);
      (*times)["propagation"].push_back(st->propagation);
      (*times)["msckf"].push_back(st->msckf);
      (*times)["slam"].push_back(st->slam);
      (*times)["update"].push_back(st->update());
      (*times)["marginalization"].push_back(st->marginalization);
      (*times)["total"].push_back(st->total);
    }
    sum_tracked += out->features.tracked;
    sum_msckf += out->features.msckf_used;
    sum_slam += out->features.slam;
    if (options.progress_every > 0 && summary.num_images % options.progress_every == 0) {
      log << "image " << summary.num_images << "/" << total << "  t " << std::fixed
          << std::setprecision(1) << static_cast<double>(rec.t_ns - t_first_cam) * 1e-9 << " s  "
          << estimator::TrackingStateName(out->tracking) << "  tracked " << out->features.tracked
          << "  msckf " << out->features.msckf_used << "  slam " << out->features.slam
          << "  total " << std::setprecision(2) << out->timings.wall_ms.total << " ms\n";
      log.flush();
    }
  }
  summary.num_poses = static_cast<int>(poses.size());
  if (poses.empty()) {
    return FailedPreconditionError(options.dataset_dir + ": the estimator never initialized (" +
                                   std::to_string(summary.num_images) + " images)");
  }
  NV_RETURN_IF_ERROR(WriteTumTrajectory(options.out_path, poses));
  for (auto& [k, v] : times_wall) summary.stages_wall[k] = ComputeStageStats(v);
  for (auto& [k, v] : times_cpu) summary.stages_cpu[k] = ComputeStageStats(v);
  summary.mean_tracked = sum_tracked / poses.size();
  summary.mean_msckf_used = sum_msckf / poses.size();
  summary.mean_slam = sum_slam / poses.size();
  summary.seconds_total =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!options.timing_json_path.empty()) {
    NV_RETURN_IF_ERROR(WriteTimingJson(options.timing_json_path, summary));
  }
  return summary;
}

}  // namespace nerfvins::run
