// LoadDataset: reads an ASL folder + Kalibr calibration and encodes every
// frame once for the load test (client/loadtest/loadtest.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "client/loadtest/loadtest.h"
#include "nerfvins/v1/localization.pb.h"
#include "server/sensor/initial_state.h"
#include "server/sensor/io.h"
#include "server/service/conversions.h"

namespace nerfvins::client::loadtest {

namespace fs = std::filesystem;
namespace pb = ::nerfvins::v1;

const char* WireEncodingName(WireEncoding e) { return e == WireEncoding::kJpeg ? "jpeg" : "raw"; }

Result<WireEncoding> ParseWireEncoding(const std::string& name) {
  if (name == "jpeg") return WireEncoding::kJpeg;
  if (name == "raw") return WireEncoding::kRaw;
  return InvalidArgumentError("--encoding must be 'jpeg' or 'raw', got '" + name + "'");
}

Status DatasetOptions::Validate() const {
  if (dir.empty()) return InvalidArgumentError("--dataset is empty");
  if (jpeg_quality < 1 || jpeg_quality > 100)
    return InvalidArgumentError("--jpeg-quality must be in [1, 100], got " +
                                std::to_string(jpeg_quality));
  if (!std::isfinite(max_duration_s))
    return InvalidArgumentError("the dataset crop duration must be finite");
  if (init != "gt" && init != "static")
    return InvalidArgumentError("--init must be 'gt' or 'static', got '" + init + "'");
  return Status::Ok();
}

namespace {

// Median spacing of strictly increasing stamps, as a rate in Hz (0 if < 2).
double RateOf(const std::vector<int64_t>& t_ns) {
  if (t_ns.size() < 2) return 0;
  std::vector<int64_t> d;
  d.reserve(t_ns.size() - 1);
  for (size_t i = 1; i < t_ns.size(); ++i) d.push_back(t_ns[i] - t_ns[i - 1]);
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  const int64_t med = d[d.size() / 2];
  return med > 0 ? 1e9 / static_cast<double>(med) : 0;
}

std::string DefaultPath(const std::string& given, const std::string& dir, const char* file) {
  if (!given.empty()) return given;
  fs::path root(dir);
  // The calibration sits beside mav0/ (the simulator's layout).
  if (root.filename() == "mav0") root = root.parent_path();
  return (root / file).string();
}

}  // namespace

Result<std::shared_ptr<const LoadTestDataset>> LoadDataset(const DatasetOptions& options,
                                                           bool progress) {
  NV_RETURN_IF_ERROR(options.Validate());
  auto ds = std::make_shared<LoadTestDataset>();
  ds->dir = options.dir;
  const std::string camchain =
      DefaultPath(options.camchain, options.dir, "kalibr_imucam_chain.yaml");
  const std::string imu_yaml = DefaultPath(options.imu_yaml, options.dir, "kalibr_imu_chain.yaml");
  {
    Result<CameraCalibration> c = ReadKalibrCamchain(camchain, options.camera);
    if (!c.ok()) return c.status().WithContext("--camchain");
    ds->camera = *c;
    Result<ImuNoise> n = ReadKalibrImu(imu_yaml);
    if (!n.ok()) return n.status().WithContext("--imu-calib");
    ds->imu_noise = *n;
  }
  AslReadOptions ro;
  ro.read_groundtruth = options.init == "gt";
  Result<AslDataset> asl = ReadAslDataset(options.dir, ro);
  if (!asl.ok()) return asl.status().WithContext("--dataset");
  if (asl->imu.size() < 2)
    return InvalidArgumentError("--dataset " + options.dir + ": fewer than 2 IMU samples");
  if (asl->cam0.empty())
    return InvalidArgumentError("--dataset " + options.dir + ": no cam0 frames");

  const int64_t offset_ns = SecToNs(ds->camera.time_offset_s);
  ds->t0_ns = asl->imu.front().t_ns;
  const int64_t t_end_limit = options.max_duration_s > 0
                                  ? ds->t0_ns + SecToNs(options.max_duration_s)
                                  : std::numeric_limits<int64_t>::max();
  for (const ImuSample& s : asl->imu) {
    if (s.t_ns >= t_end_limit) break;
    ds->imu.push_back(s);
  }
  const int64_t t_last_imu = ds->imu.back().t_ns;

  // Frames whose imu-clock time lies inside (t0, last IMU]: the server needs
  // IMU up to a frame before it can process it.
  std::vector<const ImageRecord*> keep;
  for (const ImageRecord& r : asl->cam0) {
    const int64_t t_imu = r.t_ns + offset_ns;
    if (t_imu > ds->t0_ns && t_imu <= t_last_imu && t_imu < t_end_limit) keep.push_back(&r);
  }
  if (keep.empty())
    return InvalidArgumentError("--dataset " + options.dir +
                                ": no cam0 frame inside the IMU time range");

  // --init gt: GroundTruthStartOf (server/sensor/initial_state.h) over the
  // frames kept (the earlier ones without a state within the IMU are dropped),
  // the rule of nerfvins-run and `nerfvins-client stream`; no sigmas: the
  // server applies its preset's prior.
  if (options.init == "gt") {
    if (asl->groundtruth.empty())
      return NotFoundError("--init gt: " + options.dir +
                           " has no mav0/state_groundtruth_estimate0/data.csv (use --init static)");
    std::vector<int64_t> t_images;
    t_images.reserve(keep.size());
    for (const ImageRecord* r : keep) t_images.push_back(r->t_ns + offset_ns);
    Result<GroundTruthStart> start =
        GroundTruthStartOf(asl->groundtruth, t_images, asl->imu.front().t_ns);
    if (!start.ok()) return start.status().WithContext("--init gt: " + options.dir);
    keep.erase(keep.begin(), keep.begin() + static_cast<std::ptrdiff_t>(start->first_image));
    const GroundTruthState* g = &start->state;
    InitialState init;
    init.t_ns = g->t_ns;
    init.T_world_imu = g->T_world_imu;
    init.v_world_imu = g->v_world_imu;
    init.bias_gyro = g->bias_gyro;
    init.bias_accel = g->bias_accel;
    ds->initial_state = init;
  }

  // The protobuf size of one IMU sample inside a batch (tag + length + body).
  {
    pb::ImuBatch b;
    service::ToProto(ds->imu.front(), b.add_samples());
    ds->imu_sample_wire_bytes = static_cast<int64_t>(b.ByteSizeLong());
  }

  ds->frames.reserve(keep.size());
  const auto t_start = std::chrono::steady_clock::now();
  auto last_print = t_start;
  int64_t total_bytes = 0;
  for (size_t k = 0; k < keep.size(); ++k) {
    const ImageRecord& r = *keep[k];
    cv::Mat img;
    try {
      img = cv::imread(r.path, options.gray ? cv::IMREAD_GRAYSCALE : cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
      return InvalidArgumentError("cam0 frame " + std::to_string(r.t_ns) + ": cannot read " +
                                  r.path + ": " + e.what());
    }
    if (img.empty())
      return NotFoundError("cam0 frame " + std::to_string(r.t_ns) + ": cannot read " + r.path);
    if (img.depth() != CV_8U)
      return InvalidArgumentError("cam0 frame " + r.path + ": only 8-bit images are supported");
    if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
    if (img.channels() != 1 && img.channels() != 3)
      return InvalidArgumentError("cam0 frame " + r.path + ": " + std::to_string(img.channels()) +
                                  " channels");
    if (img.cols != ds->camera.camera.width() || img.rows != ds->camera.camera.height())
      return InvalidArgumentError("cam0 frame " + r.path + " is " + std::to_string(img.cols) + "x" +
                                  std::to_string(img.rows) + " but the calibration " + camchain +
                                  " says " + std::to_string(ds->camera.camera.width()) + "x" +
                                  std::to_string(ds->camera.camera.height()));
    EncodedFrame f;
    f.t_ns = r.t_ns;
    f.data.t_ns = r.t_ns;
    f.data.width = img.cols;
    f.data.height = img.rows;
    if (options.encoding == WireEncoding::kJpeg) {
      std::vector<uchar> buf;
      if (!cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, options.jpeg_quality}))
        return InternalError("cam0 frame " + r.path + ": JPEG encoding failed");
      f.data.encoding = FrameEncoding::kJpeg;
      f.data.data.assign(reinterpret_cast<const char*>(buf.data()), buf.size());
    } else {
      cv::Mat px = img;
      if (img.channels() == 3) cv::cvtColor(img, px, cv::COLOR_BGR2RGB);
      if (!px.isContinuous()) px = px.clone();
      f.data.encoding = px.channels() == 1 ? FrameEncoding::kMono8 : FrameEncoding::kRgb8;
      f.data.data.assign(reinterpret_cast<const char*>(px.data), px.total() * px.elemSize());
    }
    pb::ClientMessage m;
    pb::Frame* pf = m.mutable_frame();
    pf->set_t_ns(f.t_ns);
    pf->set_encoding(f.data.encoding == FrameEncoding::kJpeg    ? pb::Frame::JPEG
                     : f.data.encoding == FrameEncoding::kMono8 ? pb::Frame::MONO8
                                                                : pb::Frame::RGB8);
    pf->set_width(f.data.width);
    pf->set_height(f.data.height);
    pf->set_data(f.data.data);
    f.wire_bytes = static_cast<int64_t>(m.ByteSizeLong());
    total_bytes += f.wire_bytes;
    ds->frames.push_back(std::move(f));
    const auto now = std::chrono::steady_clock::now();
    if (progress && (now - last_print > std::chrono::seconds(2) || k + 1 == keep.size())) {
      std::fprintf(stderr, "[loadtest] encoded %zu/%zu frames (%s, %.1f MB)\n", k + 1, keep.size(),
                   WireEncodingName(options.encoding), static_cast<double>(total_bytes) / 1e6);
      last_print = now;
    }
  }
  const int64_t t_last_frame_imu = ds->frames.back().t_ns + offset_ns;
  ds->span_ns = std::max(t_last_imu, t_last_frame_imu) - ds->t0_ns;
  std::vector<int64_t> ft, it;
  for (const EncodedFrame& f : ds->frames) ft.push_back(f.t_ns);
  for (const ImuSample& s : ds->imu) it.push_back(s.t_ns);
  ds->frame_rate_hz = RateOf(ft);
  ds->imu_rate_hz = RateOf(it);
  return std::shared_ptr<const LoadTestDataset>(std::move(ds));
}

}  // namespace nerfvins::client::loadtest
