#include "client/cli/stream.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "server/sensor/initial_state.h"
#include "server/sensor/io.h"

namespace nerfvins::client {
namespace fs = std::filesystem;

Status StreamOptions::Validate() const {
  if (dataset_dir.empty()) return InvalidArgumentError("--dataset is required");
  if (!calibration_name.empty() && (!camchain_path.empty() || !imu_calib_path.empty()))
    return InvalidArgumentError("--calib-name excludes --calib / --imu-calib");
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return InvalidArgumentError("--jpeg-quality must be in [1, 100], got " +
                                std::to_string(jpeg_quality));
  if (imu_batch_size < 1 || imu_batch_size > 10000)
    return InvalidArgumentError("--imu-batch must be in [1, 10000], got " +
                                std::to_string(imu_batch_size));
  if (max_frames < 0) return InvalidArgumentError("--max-frames must be >= 0");
  if (!(static_imu_lookback_s >= 0) || !std::isfinite(static_imu_lookback_s))
    return InvalidArgumentError("--static-imu-lookback must be >= 0 s");
  if (!(status_period_s >= 0)) return InvalidArgumentError("status period must be >= 0");
  if (!map_alignment.empty() && map_id.empty())
    return InvalidArgumentError("--map-alignment needs --map");
  if (!map_alignment.empty() && init == InitMode::kGroundTruth)
    return InvalidArgumentError(
        "--map-alignment: with --init gt the session starts in the map's world (leave it out)");
  if (!map_id.empty() && init != InitMode::kGroundTruth && map_alignment.empty())
    return InvalidArgumentError(
        "a map session with --init static needs --map-alignment (identity or \"x y z qx qy qz "
        "qw [s]\"): the session's own world is not the map's");
  if (!map_alignment.empty()) {
    Result<Sim3d> T = ReadSim3dArgument(map_alignment);
    if (!T.ok()) return InvalidArgumentError("--map-alignment: " + T.status().message());
  }
  return Status::Ok();
}

Result<InitialState> PickGroundTruthInitialState(const AslDataset& dataset, double time_offset_s) {
  if (dataset.groundtruth.empty())
    return NotFoundError("--init gt: " + dataset.root +
                         " has no mav0/state_groundtruth_estimate0/data.csv");
  if (dataset.cam0.empty())
    return NotFoundError("--init gt: " + dataset.root + " has no camera frames");
  // The state nerfvins-run --init gt starts from (server/sensor/initial_state.h);
  // no sigmas: the server applies its preset's prior (InitialStateCovariance).
  // The frames before its first usable image are not sent (BuildStreamOrder).
  if (dataset.imu.empty()) return InvalidArgumentError(dataset.root + ": no IMU samples");
  std::vector<int64_t> t_images;
  t_images.reserve(dataset.cam0.size());
  for (const ImageRecord& r : dataset.cam0) t_images.push_back(r.t_ns + SecToNs(time_offset_s));
  Result<GroundTruthStart> start =
      GroundTruthStartOf(dataset.groundtruth, t_images, dataset.imu.front().t_ns);
  if (!start.ok()) return start.status().WithContext("--init gt: " + dataset.root);
  const GroundTruthState& g = start->state;
  InitialState s;
  s.t_ns = g.t_ns;
  s.T_world_imu = g.T_world_imu;
  s.v_world_imu = g.v_world_imu;
  s.bias_gyro = g.bias_gyro;
  s.bias_accel = g.bias_accel;
  return s;
}

Result<std::vector<StreamEvent>> BuildStreamOrder(const AslDataset& ds, double time_offset_s,
                                                  int64_t initial_state_t_ns,
                                                  double static_imu_lookback_s, int max_frames) {
  std::vector<StreamEvent> out;
  if (ds.imu.empty()) return InvalidArgumentError(ds.root + ": no IMU samples");
  if (ds.cam0.empty()) return InvalidArgumentError(ds.root + ": no cam0 frames");
  const int64_t td = SecToNs(time_offset_s);
  size_t imu_i = 0;
  const int64_t t_from = initial_state_t_ns >= 0
                             ? initial_state_t_ns
                             : ds.cam0.front().t_ns + td -
                                   static_cast<int64_t>(std::llround(static_imu_lookback_s * 1e9));
  while (imu_i + 1 < ds.imu.size() && ds.imu[imu_i + 1].t_ns <= t_from) ++imu_i;
  if (initial_state_t_ns >= 0 && ds.imu[imu_i].t_ns > initial_state_t_ns)
    return InvalidArgumentError(ds.root +
                                ": the IMU starts after the initial (ground-truth) state");
  size_t num_frames = ds.cam0.size();
  if (max_frames > 0) num_frames = std::min(num_frames, static_cast<size_t>(max_frames));
  out.reserve(ds.imu.size() - imu_i + num_frames);
  for (size_t k = 0; k < num_frames; ++k) {
    const int64_t t_imu = ds.cam0[k].t_ns + td;
    // Frames before the initial state (GroundTruthStartOf skipped them) are not sent.
    if (initial_state_t_ns >= 0 && t_imu < initial_state_t_ns) continue;
    while (imu_i < ds.imu.size()) {
      const int64_t t = ds.imu[imu_i].t_ns;
      out.push_back({t, false, imu_i++});
      if (t >= t_imu) break;
    }
    out.push_back({t_imu, true, k});
  }
  return out;  // the stream ends with the last frame (IMU after it is not used)
}

namespace {

Result<FrameData> LoadFrame(const ImageRecord& rec, FrameEncoding enc, int jpeg_quality,
                            bool color) {
  FrameData f;
  f.t_ns = rec.t_ns;
  const std::string ext = fs::path(rec.path).extension().string();
  const bool png_file = ext == ".png" || ext == ".PNG";
  if (enc == FrameEncoding::kPng && png_file && color) {
    std::ifstream in(rec.path, std::ios::binary);
    if (!in) return NotFoundError("cannot read image " + rec.path);
    std::stringstream ss;
    ss << in.rdbuf();
    f.encoding = FrameEncoding::kPng;
    f.data = ss.str();
    return f;  // sent as is (lossless, no re-encoding)
  }
  // Grey as nerfvins-run reads it (IMREAD_GRAYSCALE), or the file's colours.
  cv::Mat img = cv::imread(rec.path, color ? cv::IMREAD_UNCHANGED : cv::IMREAD_GRAYSCALE);
  if (img.empty()) return InvalidArgumentError("cannot decode image " + rec.path);
  if (img.depth() != CV_8U) img.convertTo(img, CV_8U, img.depth() == CV_16U ? 1.0 / 257.0 : 1.0);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  f.width = img.cols;
  f.height = img.rows;
  if (enc == FrameEncoding::kMono8 || enc == FrameEncoding::kRgb8) {
    if (img.channels() == 1) {
      f.encoding = FrameEncoding::kMono8;
      f.data.assign(reinterpret_cast<const char*>(img.data), img.total());
    } else {
      cv::Mat rgb;
      cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB);
      f.encoding = FrameEncoding::kRgb8;
      f.data.assign(reinterpret_cast<const char*>(rgb.data), rgb.total() * 3);
    }
    return f;
  }
  std::vector<uchar> buf;
  const bool jpeg = enc == FrameEncoding::kJpeg;
  const std::vector<int> params = jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, jpeg_quality}
                                       : std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 1};
  if (!cv::imencode(jpeg ? ".jpg" : ".png", img, buf, params))
    return InternalError("cannot encode " + rec.path);
  f.encoding = enc;
  f.data.assign(reinterpret_cast<const char*>(buf.data()), buf.size());
  return f;
}

}  // namespace

Result<StreamSummary> RunStream(const StreamOptions& o, std::ostream& log) {
  NV_RETURN_IF_ERROR(o.Validate());
  const auto t_start = std::chrono::steady_clock::now();

  // ---- data and calibration ---------------------------------------------------
  NV_ASSIGN_OR_RETURN(AslDataset ds, ReadAslDataset(o.dataset_dir));
  SessionOptions so;
  double time_offset_s = 0.0;
  if (!o.calibration_name.empty()) {
    so.calibration_name = o.calibration_name;
    // The offset is the server's; only used here for ordering and the output stamps.
    const std::string cc = (fs::path(o.dataset_dir) / "kalibr_imucam_chain.yaml").string();
    if (fs::exists(cc)) {
      Result<CameraCalibration> c = ReadKalibrCamchain(cc);
      if (c.ok()) time_offset_s = c->time_offset_s;
    }
  } else {
    const std::string cc = o.camchain_path.empty()
                               ? (fs::path(o.dataset_dir) / "kalibr_imucam_chain.yaml").string()
                               : o.camchain_path;
    const std::string ic = o.imu_calib_path.empty()
                               ? (fs::path(o.dataset_dir) / "kalibr_imu_chain.yaml").string()
                               : o.imu_calib_path;
    Result<CameraCalibration> cam = ReadKalibrCamchain(cc);
    if (!cam.ok()) return cam.status().WithContext("--calib");
    Result<ImuNoise> imu = ReadKalibrImu(ic);
    if (!imu.ok()) return imu.status().WithContext("--imu-calib");
    so.camera = *cam;
    so.imu_noise = *imu;
    time_offset_s = cam->time_offset_s;
  }
  if (o.init == InitMode::kGroundTruth) {
    NV_ASSIGN_OR_RETURN(InitialState init, PickGroundTruthInitialState(ds, time_offset_s));
    so.initial_state = init;
  }
  so.map_id = o.map_id;
  if (!o.map_id.empty()) {
    if (so.initial_state) {
      so.initial_state_in_map = true;  // ground truth is in the map's (mapping run's) world
    } else {
      NV_ASSIGN_OR_RETURN(so.T_map_world,
                          ReadSim3dArgument(o.map_alignment));  // Validate checked it
    }
  }
  so.preset = o.preset;
  so.estimator_overrides_yaml = o.estimator_overrides_yaml;
  so.lossless = o.lossless;
  so.send_predicted_poses = o.predicted_poses;
  so.client_name = o.client_name;
  so.imu_batch_size = o.imu_batch_size;

  // ---- the device order (nerfvins-run's) ----------------------------------------
  NV_ASSIGN_OR_RETURN(
      std::vector<StreamEvent> events,
      BuildStreamOrder(ds, time_offset_s, so.initial_state ? so.initial_state->t_ns : -1,
                       o.static_imu_lookback_s, o.max_frames));
  const int64_t offset_ns = SecToNs(time_offset_s);
  size_t num_frames = 0;
  for (const StreamEvent& e : events) num_frames += e.is_frame;

  // ---- connect and open ---------------------------------------------------------
  NV_ASSIGN_OR_RETURN(std::unique_ptr<Client> client, Client::Connect(o.connect));
  StreamSummary summary;
  std::mutex mu;
  std::vector<PoseUpdate> poses;
  std::atomic<int64_t> dropped{0};
  std::atomic<double> last_latency{0.0};
  SessionCallbacks cb;
  cb.on_pose = [&](const PoseUpdate& p) {
    dropped = p.frames_dropped;
    last_latency = p.latency_ms;
    std::lock_guard<std::mutex> lk(mu);
    poses.push_back(p);
  };
  Result<std::unique_ptr<Session>> session = client->OpenSession(so, cb);
  if (!session.ok())
    return session.status().WithContext("opening the session on " + o.connect.address);
  summary.info = (*session)->info();
  log << "session " << summary.info.session_id << " on " << o.connect.address << " (server "
      << summary.info.server_version << ", preset '" << summary.info.preset << "'"
      << (summary.info.lossless ? ", lossless" : "") << "): " << num_frames << " frames, "
      << events.size() - num_frames << " imu samples, "
      << (o.realtime ? "realtime" : "as fast as the server accepts") << "\n";

  // ---- live status line ---------------------------------------------------------
  std::atomic<bool> sending_done{false};
  std::atomic<int64_t> frames_sent{0};
  std::condition_variable status_cv;
  std::mutex status_mu;
  bool status_stop = false;
  auto status_line = [&] {
    std::ostringstream os;
    os << "\r[stream] frames sent " << frames_sent.load() << "/" << num_frames << ", poses "
       << (*session)->poses_received() << ", dropped " << dropped.load() << ", latency "
       << std::fixed << std::setprecision(1) << last_latency.load() << " ms   ";
    return os.str();
  };
  std::thread status_thread;
  if (o.status_period_s > 0) {
    status_thread = std::thread([&] {
      std::unique_lock<std::mutex> lk(status_mu);
      while (!status_stop) {
        status_cv.wait_for(lk, std::chrono::duration<double>(o.status_period_s));
        log << status_line() << std::flush;
      }
    });
  }
  auto stop_status = [&] {
    if (!status_thread.joinable()) return;
    {
      std::lock_guard<std::mutex> lk(status_mu);
      status_stop = true;
    }
    status_cv.notify_all();
    status_thread.join();
    log << "\n";
  };

  // ---- send ---------------------------------------------------------------------
  Status send_status;
  const int64_t t0 = events.empty() ? 0 : events.front().t_imu_ns;
  const auto wall0 = std::chrono::steady_clock::now();
  for (const StreamEvent& e : events) {
    if (o.realtime)
      std::this_thread::sleep_until(wall0 + std::chrono::nanoseconds(e.t_imu_ns - t0));
    if (e.is_frame) {
      Result<FrameData> f = LoadFrame(ds.cam0[e.index], o.encoding, o.jpeg_quality, o.color);
      if (!f.ok()) {
        send_status = f.status();
        break;
      }
      send_status = (*session)->PushFrame(*f);
      if (send_status.ok()) ++frames_sent;
    } else {
      send_status = (*session)->PushImu(ds.imu[e.index]);
      if (send_status.ok()) ++summary.imu_sent;
    }
    if (!send_status.ok()) break;
  }
  sending_done = true;
  Status final_status;
  if (send_status.ok()) {
    final_status = (*session)->Close("end of dataset");
  } else if ((*session)->done()) {
    final_status = (*session)->final_status();
  } else {
    (*session)->Cancel();
    final_status = send_status;
  }
  stop_status();
  if (!final_status.ok()) {
    return Status(final_status.code(), "the stream ended with " + final_status.ToString());
  }
  if (!send_status.ok()) return send_status;

  // ---- results ------------------------------------------------------------------
  summary.frames_sent = frames_sent.load();
  summary.poses_received = (*session)->poses_received();
  if (auto s = (*session)->summary()) summary.frames_dropped = s->frames_dropped;
  double sum_latency = 0;
  int64_t sum_map_matches = 0;
  for (const PoseUpdate& p : poses) {
    sum_latency += p.latency_ms;
    if (p.num_map_matches > 0) {
      ++summary.poses_with_map_matches;
      sum_map_matches += p.num_map_matches;
    }
    summary.max_latency_ms = std::max(summary.max_latency_ms, p.latency_ms);
    if (p.tracking == TrackingState::kInitializing || p.tracking == TrackingState::kUnspecified)
      continue;
    StampedPose sp;
    sp.t_s = NsToSec(p.t_ns + offset_ns);
    sp.T_world_body = p.T_world_imu;
    sp.cov_rotation = p.covariance.topLeftCorner<3, 3>();
    sp.cov_position = p.covariance.bottomRightCorner<3, 3>();
    summary.trajectory.push_back(sp);
  }
  summary.mean_latency_ms = poses.empty() ? 0.0 : sum_latency / static_cast<double>(poses.size());
  if (summary.poses_with_map_matches > 0) {
    summary.mean_map_matches =
        static_cast<double>(sum_map_matches) / static_cast<double>(summary.poses_with_map_matches);
    const double span_s = poses.size() > 1 ? NsToSec(poses.back().t_ns - poses.front().t_ns) : 0.0;
    if (span_s > 0)
      summary.map_update_rate_hz = static_cast<double>(summary.poses_with_map_matches) / span_s;
  }
  summary.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  if (!o.out_path.empty()) NV_RETURN_IF_ERROR(WriteTumTrajectory(o.out_path, summary.trajectory));
  log << "done: " << summary.frames_sent << " frames sent, " << summary.poses_received << " poses, "
      << summary.frames_dropped << " dropped, latency mean " << std::fixed << std::setprecision(1)
      << summary.mean_latency_ms << " ms / max " << summary.max_latency_ms << " ms, "
      << summary.seconds << " s" << (o.out_path.empty() ? std::string() : ", wrote " + o.out_path)
      << "\n";
  if (!o.map_id.empty()) {
    log << "map '" << o.map_id << "': " << summary.poses_with_map_matches << " of " << poses.size()
        << " poses fused map matches (" << std::setprecision(2) << summary.map_update_rate_hz
        << " Hz), " << std::setprecision(1) << summary.mean_map_matches << " matches each\n";
  }
  return summary;
}

}  // namespace nerfvins::client
