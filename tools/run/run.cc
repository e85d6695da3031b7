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

#include "nerfvins/sdk/map_folder.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/initial_state.h"
#include "server/sensor/io.h"
#include "server/session/session_opener.h"

namespace nerfvins::run {
namespace fs = std::filesystem;
using estimator::Estimator;
using estimator::EstimatorOptions;
using estimator::EstimatorOutput;
using estimator::Localizer;
using estimator::LocalizerOptions;
using estimator::Stopwatch;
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
  if (threads < 1)
    return InvalidArgumentError("run: --threads must be >= 1, got " + std::to_string(threads));
  if (map_dir.empty() &&
      (!renderer.empty() || !renderer_config_path.empty() || !descriptor.empty())) {
    return InvalidArgumentError("run: --renderer, --renderer-config and --descriptor need --map");
  }
  if (map_synchronous < -1 || map_synchronous > 1)
    return InvalidArgumentError("run: map_synchronous must be -1, 0 or 1");
  if (map_alignment.empty()) return InvalidArgumentError("run: --map-alignment is empty");
  if (!init_position_offset_m.allFinite())
    return InvalidArgumentError("run: the initial position offset is not finite");
  if (!(init_position_sigma_m >= 0) || !std::isfinite(init_position_sigma_m))
    return InvalidArgumentError("run: the initial position sigma must be >= 0");
  if (init != InitMode::kGroundTruth &&
      (!init_position_offset_m.isZero() || init_zero_bias || init_position_sigma_m > 0)) {
    return InvalidArgumentError("run: initial-state perturbations need --init gt");
  }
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
                          "total", "vio_thread"}) {
      auto it = table->find(k);
      if (it == table->end()) continue;
      os << "  " << std::left << std::setw(18) << k << std::right << std::setw(8)
         << it->second.median << std::setw(10) << it->second.p95 << std::setw(10) << it->second.mean
         << std::setw(10) << it->second.max << "\n";
    }
  }
  if (map_enabled) {
    os << "map updates (" << renderer_name << " + " << descriptor_name << "): submitted "
       << map_submitted << ", applied " << map_applied << " (" << map_rate_hz << " Hz), dropped "
       << map_dropped << ", failed " << map_failed << ", skipped " << map_skipped << ", stale "
       << map_stale << "\n  per update: matches " << mean_matches_per_update << ", inliers "
       << mean_inliers_per_update << "\n";
    os << "map job wall ms    median ms    p95 ms   mean ms    max ms\n";
    for (const char* k : {"render", "upsample", "describe", "match", "job", "map_update"}) {
      auto it = map_stages.find(k);
      if (it == map_stages.end()) continue;
      os << "  " << std::left << std::setw(18) << k << std::right << std::setw(8)
         << it->second.median << std::setw(10) << it->second.p95 << std::setw(10) << it->second.mean
         << std::setw(10) << it->second.max << "\n";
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
    j["stages_ms"]["wall"][k] = {
        {"median", v.median}, {"p95", v.p95}, {"mean", v.mean}, {"max", v.max}};
  }
  for (const auto& [k, v] : s.stages_cpu) {
    j["stages_ms"]["cpu"][k] = {
        {"median", v.median}, {"p95", v.p95}, {"mean", v.mean}, {"max", v.max}};
  }
  if (s.map_enabled) {
    nlohmann::json m;
    m["renderer"] = s.renderer_name;
    m["descriptor"] = s.descriptor_name;
    m["submitted"] = s.map_submitted;
    m["dropped"] = s.map_dropped;
    m["completed"] = s.map_completed;
    m["failed"] = s.map_failed;
    m["skipped"] = s.map_skipped;
    m["stale"] = s.map_stale;
    m["applied"] = s.map_applied;
    m["rate_hz"] = s.map_rate_hz;
    m["matches_per_update"] = s.mean_matches_per_update;
    m["inliers_per_update"] = s.mean_inliers_per_update;
    for (const auto& [k, v] : s.map_stages) {
      m["stages_ms"][k] = {{"median", v.median}, {"p95", v.p95}, {"mean", v.mean}, {"max", v.max}};
    }
    j["map"] = m;
  }
  std::ofstream f(path);
  if (!f) return InvalidArgumentError(path + ": cannot open for writing");
  f << j.dump(2) << "\n";
  if (!f) return DataLossError(path + ": write failed");
  return Status::Ok();
}

}  // namespace

Result<Sim3d> ParseMapAlignment(const std::string& text) {
  Result<Sim3d> T = ReadSim3dArgument(text);
  if (!T.ok()) {
    return InvalidArgumentError("--map-alignment: " + T.status().message() +
                                " (auto | identity | gt-first | \"x y z qx qy qz qw [s]\")");
  }
  return T;
}

namespace {

/// The map folder as a session sees it: the one place nerfvins-run reads
/// map.yaml (renderer.name; map.yaml names no descriptor) and verifies the
/// model checksum (nerfvins/sdk/map_folder.h).
Result<session::MapSource> MapSourceOfFolder(const std::string& map_dir) {
  NV_ASSIGN_OR_RETURN(nerfvins::map::MapYaml meta, nerfvins::map::OpenMapFolder(map_dir));
  session::MapSource src;
  src.dir = map_dir;
  src.name = map_dir;
  src.renderer = meta.renderer_name;
  return src;
}

Result<std::string> ReadTextFile(const std::string& path, const std::string& flag) {
  std::ifstream f(path);
  if (!f) return NotFoundError(flag + ": cannot open '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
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
  LocalizerOptions lopts;
  if (!options.config_path.empty()) {
    NV_ASSIGN_OR_RETURN(lopts, estimator::LoadLocalizerOptions(options.config_path));
  }
  if (options.map_synchronous >= 0) lopts.map.synchronous = options.map_synchronous == 1;
  const EstimatorOptions& eopts = lopts.estimator;
  session::SessionRequest request;
  request.options = lopts;
  request.calibration = calib;
  request.imu_noise = noise;

  const int64_t td_ns = static_cast<int64_t>(std::llround(calib.time_offset_s * 1e9));
  const int64_t t_first_cam = data.cam0.front().t_ns;
  const int64_t t_begin = t_first_cam + static_cast<int64_t>(std::llround(options.start_s * 1e9));
  const int64_t t_end = options.duration_s > 0
                            ? t_begin + static_cast<int64_t>(std::llround(options.duration_s * 1e9))
                            : std::numeric_limits<int64_t>::max();
  size_t first_img = 0;
  while (first_img < data.cam0.size() && data.cam0[first_img].t_ns < t_begin) ++first_img;
  if (first_img >= data.cam0.size()) {
    return InvalidArgumentError("run: no image at or after --start " +
                                std::to_string(options.start_s) + " s");
  }

  // The IMU starts at the last sample at or before the initial state.
  size_t imu_i = 0;
  if (options.init == InitMode::kGroundTruth) {
    if (data.groundtruth.empty()) {
      return InvalidArgumentError(options.dataset_dir +
                                  ": --init gt needs mav0/state_groundtruth_estimate0/data.csv");
    }
    // The state is propagated from there to the first image; the images
    // before the first that has a state within the IMU's range are skipped.
    if (data.imu.empty()) return InvalidArgumentError(options.dataset_dir + ": no IMU samples");
    std::vector<int64_t> t_images;
    for (size_t k = first_img; k < data.cam0.size(); ++k)
      t_images.push_back(data.cam0[k].t_ns + td_ns);
    Result<GroundTruthStart> start =
        GroundTruthStartOf(data.groundtruth, t_images, data.imu.front().t_ns);
    if (!start.ok()) return start.status().WithContext(options.dataset_dir + ": --init gt");
    first_img += start->first_image;
    const GroundTruthState& g = start->state;
    while (imu_i + 1 < data.imu.size() && data.imu[imu_i + 1].t_ns <= g.t_ns) ++imu_i;
    if (data.imu[imu_i].t_ns > g.t_ns) {
      return InvalidArgumentError(options.dataset_dir +
                                  ": the IMU starts after the ground truth state");
    }
    session::SessionInitialState init;
    init.t_imu_ns = g.t_ns;
    init.origin = "--init gt";
    init.x.R_world_imu = g.T_world_imu.R();
    init.x.p_world_imu = g.T_world_imu.p() + options.init_position_offset_m;
    init.x.v_world_imu = g.v_world_imu;
    init.x.bias_gyro = options.init_zero_bias ? Vec3::Zero() : g.bias_gyro;
    init.x.bias_accel = options.init_zero_bias ? Vec3::Zero() : g.bias_accel;
    if (options.init_position_sigma_m > 0) {
      // The initializer's prior with a wider position block.
      InitialStateSigmas sigmas = estimator::InitialSigmasOf(eopts.initializer);
      sigmas.position_m = options.init_position_sigma_m;
      init.covariance = InitialStateCovariance(init.x.R_world_imu, sigmas);
    }
    request.initial_state = init;
  } else {
    // Static: all IMU from shortly before the first image (the detector looks back).
    const int64_t t_from = data.cam0[first_img].t_ns + td_ns -
                           static_cast<int64_t>(3.0 * eopts.initializer.window_s * 1e9);
    while (imu_i + 1 < data.imu.size() && data.imu[imu_i + 1].t_ns <= t_from) ++imu_i;
  }

  // The map and its alignment.
  std::string alignment = options.map_alignment;
  if (!options.map_dir.empty()) {
    if (alignment == "auto") {
      // No silent ground truth: with --init static the run's world is its own
      // (gravity-aligned, yaw from the initializer), not the map's, and no
      // map-based initialization exists yet (issue 15).
      if (options.init != InitMode::kGroundTruth) {
        return InvalidArgumentError(
            "--map-alignment auto needs --init gt (the run then starts in the map's world); with "
            "--init static give the alignment: an explicit \"x y z qx qy qz qw [s]\", identity, "
            "or gt-first (an evaluation ablation that reads the ground truth)");
      }
      alignment = "identity";
    }
    NV_ASSIGN_OR_RETURN(request.map, MapSourceOfFolder(options.map_dir));
    request.plugins.renderer = options.renderer;
    request.plugins.descriptor = options.descriptor;
    if (!options.renderer_config_path.empty()) {
      NV_ASSIGN_OR_RETURN(request.plugins.renderer_config,
                          ReadTextFile(options.renderer_config_path, "--renderer-config"));
    }
    if (alignment == "identity") {
      request.T_map_world = Sim3d::Identity();
    } else if (alignment == "gt-first") {
      if (data.groundtruth.empty()) {
        return InvalidArgumentError(options.dataset_dir +
                                    ": --map-alignment gt-first needs ground truth");
      }
    } else {
      NV_ASSIGN_OR_RETURN(Sim3d T, ParseMapAlignment(alignment));
      request.T_map_world = T;
    }
  }
  PluginHostOptions host_options;
  host_options.search_dirs = options.plugin_dirs;
  NV_ASSIGN_OR_RETURN(PluginHost host, PluginHost::Create(host_options));
  NV_ASSIGN_OR_RETURN(session::OpenedSession opened, session::OpenSession(request, host));
  std::unique_ptr<Localizer> loc = std::move(opened.localizer);
  Estimator* est = &loc->estimator();
  if (opened.plugins) {
    log << "map " << options.map_dir << ": renderer " << opened.plugins->renderer << ", descriptor "
        << opened.plugins->descriptor << ", alignment " << alignment << ", "
        << (lopts.map.synchronous ? "synchronous" : "worker thread") << "\n";
  }

  RunSummary summary;
  summary.map_enabled = opened.plugins.has_value();
  if (opened.plugins) {
    summary.renderer_name = opened.plugins->renderer;
    summary.descriptor_name = opened.plugins->descriptor;
  }
  std::vector<StampedPose> poses;
  std::map<std::string, std::vector<double>> times_wall, times_cpu, map_times;
  double sum_tracked = 0, sum_msckf = 0, sum_slam = 0;
  auto record_jobs = [&](const std::vector<estimator::MapJobReport>& jobs) {
    for (const estimator::MapJobReport& j : jobs) {
      if (!j.ok) continue;
      map_times["render"].push_back(j.timings.render_ms);
      map_times["upsample"].push_back(j.timings.upsample_ms);
      map_times["describe"].push_back(j.timings.describe_ms);
      map_times["match"].push_back(j.timings.match_ms);
      map_times["job"].push_back(j.timings.total_ms);
      if (j.applied) map_times["map_update"].push_back(j.update_ms);
    }
  };
  bool was_initialized = est->initialized();
  const size_t total = data.cam0.size() - first_img;
  int64_t t_first_pose = -1, t_last_pose = -1;
  for (size_t k = first_img; k < data.cam0.size() && data.cam0[k].t_ns <= t_end; ++k) {
    const ImageRecord& rec = data.cam0[k];
    const int64_t t_imu = rec.t_ns + td_ns;
    while (imu_i < data.imu.size()) {
      const ImuSample& s = data.imu[imu_i];
      Status st = loc->AddImu(s);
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
    const Stopwatch vio_watch;
    Result<estimator::LocalizerOutput> lout = loc->AddImage(rec.t_ns, img);
    const double vio_wall_ms = vio_watch.WallMs();
    const double vio_cpu_ms = vio_watch.CpuMs();
    if (!lout.ok()) return lout.status().WithContext(rec.path);
    record_jobs(lout->map_jobs);
    const EstimatorOutput* out = &lout->estimate;
    ++summary.num_images;
    if (est->initialized() != was_initialized && !est->initialized()) ++summary.num_resets;
    was_initialized = est->initialized();
    if (out->tracking == TrackingState::kInitializing) continue;
    if (loc->has_map() && !loc->map_aligned()) {
      // gt-first: align the map once the estimator has a pose.
      std::optional<SE3d> T_gt = GroundTruthPoseAt(data.groundtruth, t_imu);
      if (T_gt) {
        const Sim3d T(T_gt.value() * out->T_world_imu.inverse());
        NV_RETURN_IF_ERROR(loc->AlignMap(T));
        log << "map aligned at t " << std::fixed << std::setprecision(2)
            << static_cast<double>(rec.t_ns - t_first_cam) * 1e-9 << " s from the ground truth\n";
      }
    }
    if (summary.t_init_s < 0)
      summary.t_init_s = static_cast<double>(rec.t_ns - t_first_cam) * 1e-9 - options.start_s;
    if (out->tracking == TrackingState::kLost) ++summary.num_lost;
    if (out->zupt) ++summary.num_zupt;
    StampedPose p;
    p.t_s = static_cast<double>(rec.t_ns + td_ns) * 1e-9;
    p.T_world_body = out->T_world_imu;
    p.cov_rotation = Mat3(out->pose_covariance.topLeftCorner<3, 3>());
    p.cov_position = Mat3(out->pose_covariance.bottomRightCorner<3, 3>());
    poses.push_back(p);
    if (t_first_pose < 0) t_first_pose = rec.t_ns;
    t_last_pose = rec.t_ns;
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
    times_wall["vio_thread"].push_back(vio_wall_ms);
    times_cpu["vio_thread"].push_back(vio_cpu_ms);
    sum_tracked += out->features.tracked;
    sum_msckf += out->features.msckf_used;
    sum_slam += out->features.slam;
    if (options.progress_every > 0 && summary.num_images % options.progress_every == 0) {
      log << "image " << summary.num_images << "/" << total << "  t " << std::fixed
          << std::setprecision(1) << static_cast<double>(rec.t_ns - t_first_cam) * 1e-9 << " s  "
          << estimator::TrackingStateName(out->tracking) << "  tracked " << out->features.tracked
          << "  msckf " << out->features.msckf_used << "  slam " << out->features.slam << "  total "
          << std::setprecision(2) << out->timings.wall_ms.total << " ms";
      if (loc->has_map()) {
        const estimator::MapStats ms = loc->map_stats();
        log << "  map applied " << ms.applied << "/" << ms.submitted << " inliers "
            << (ms.applied ? static_cast<double>(ms.inliers) / ms.applied : 0.0);
      }
      log << "\n";
      log.flush();
    }
  }
  {
    NV_ASSIGN_OR_RETURN(std::vector<estimator::MapJobReport> last, loc->Finish());
    record_jobs(last);
  }
  summary.num_poses = static_cast<int>(poses.size());
  if (poses.empty()) {
    return FailedPreconditionError(options.dataset_dir + ": the estimator never initialized (" +
                                   std::to_string(summary.num_images) + " images)");
  }
  NV_RETURN_IF_ERROR(WriteTumTrajectory(options.out_path, poses));
  for (auto& [k, v] : times_wall) summary.stages_wall[k] = ComputeStageStats(v);
  for (auto& [k, v] : times_cpu) summary.stages_cpu[k] = ComputeStageStats(v);
  for (auto& [k, v] : map_times) summary.map_stages[k] = ComputeStageStats(v);
  summary.mean_tracked = sum_tracked / poses.size();
  summary.mean_msckf_used = sum_msckf / poses.size();
  summary.mean_slam = sum_slam / poses.size();
  if (loc->has_map()) {
    const estimator::MapStats ms = loc->map_stats();
    summary.map_submitted = ms.submitted;
    summary.map_dropped = ms.dropped;
    summary.map_completed = ms.completed;
    summary.map_failed = ms.failed;
    summary.map_skipped = ms.skipped;
    summary.map_stale = ms.stale;
    summary.map_applied = ms.applied;
    if (ms.applied > 0) {
      summary.mean_matches_per_update = static_cast<double>(ms.matches) / ms.applied;
      summary.mean_inliers_per_update = static_cast<double>(ms.inliers) / ms.applied;
    }
    const double span_s = static_cast<double>(t_last_pose - t_first_pose) * 1e-9;
    if (span_s > 0) summary.map_rate_hz = static_cast<double>(ms.applied) / span_s;
  }
  summary.seconds_total =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!options.timing_json_path.empty()) {
    NV_RETURN_IF_ERROR(WriteTimingJson(options.timing_json_path, summary));
  }
  return summary;
}

}  // namespace nerfvins::run
