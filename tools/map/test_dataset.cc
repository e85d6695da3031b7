#include "tools/map/test_dataset.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "server/sensor/io.h"

namespace nerfvins::map::testing {

namespace fs = std::filesystem;

SE3d TinyTrajectory(int64_t t_ns, int64_t t0_ns) {
  const double t = NsToSec(t_ns - t0_ns);
  const Quat q = ExpQuat(Vec3(0.05 * std::sin(1.3 * t), 0.03 * std::cos(0.7 * t), 0.5 * t));
  return SE3d(q, Vec3(0.4 * t, 0.1 * std::sin(t), 1.0 + 0.05 * t));
}

Result<TinyDataset> WriteTinyDataset(const std::string& root, const TinyDatasetOptions& o) {
  TinyDataset d;
  d.root = root;
  d.t0_ns = 1'000'000'000'000;  // 1000 s
  d.time_offset_s = o.time_offset_s;
  NV_ASSIGN_OR_RETURN(d.camera,
                      Camera::Create(o.width, o.height, 0.8 * o.width, 0.8 * o.width,
                                     0.5 * (o.width - 1) + 1.3, 0.5 * (o.height - 1) - 0.7,
                                     DistortionModel::kRadtan, Vec4(-0.12, 0.02, 1e-4, -2e-4)));
  // Camera looking along the IMU's x axis (OpenCV axes), 5 cm forward.
  Mat3 R_imu_cam;
  R_imu_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  d.T_imu_cam = SE3d(R_imu_cam, Vec3(0.05, 0.0, 0.02));
  std::error_code ec;
  const fs::path mav0 = fs::path(root) / "mav0";
  fs::create_directories(mav0 / "imu0", ec);
  fs::create_directories(mav0 / "cam0" / "data", ec);
  fs::create_directories(mav0 / "state_groundtruth_estimate0", ec);
  if (ec) return InternalError("cannot create '" + mav0.string() + "': " + ec.message());

  const double duration_s = o.frames / o.rate_hz + 0.2;
  std::vector<ImuSample> imu;
  std::vector<GroundTruthState> gt;
  for (int64_t t = d.t0_ns; t <= d.t0_ns + SecToNs(duration_s); t += 5'000'000) {
    imu.push_back({t, Vec3(0, 0, 0.5), Vec3(0, 0, 9.81)});
    GroundTruthState g;
    g.t_ns = t;
    g.T_world_imu = TinyTrajectory(t, d.t0_ns);
    gt.push_back(g);
  }
  NV_RETURN_IF_ERROR(WriteAslImuCsv((mav0 / "imu0" / "data.csv").string(), imu));
  if (o.write_groundtruth)
    NV_RETURN_IF_ERROR(
        WriteAslGroundTruthCsv((mav0 / "state_groundtruth_estimate0" / "data.csv").string(), gt));
  // Frames start 0.1 s in, so t_cam + offset is inside the ground truth.
  for (int i = 0; i < o.frames; ++i) {
    const int64_t t = d.t0_ns + SecToNs(0.1 + i / o.rate_hz);
    d.frame_stamps_ns.push_back(t);
    std::mt19937 rng(static_cast<uint32_t>(1000 + i));
    cv::Mat img(o.height, o.width, CV_8UC1, cv::Scalar(40 + i % 50));
    std::uniform_int_distribution<int> ux(0, o.width - 1), uy(0, o.height - 1), g(0, 255), s(3, 20);
    for (int k = 0; k < 40; ++k)
      cv::rectangle(img, cv::Rect(ux(rng), uy(rng), s(rng), s(rng)), cv::Scalar(g(rng)),
                    cv::FILLED);
    const std::string name = std::to_string(t) + ".png";
    if (!cv::imwrite((mav0 / "cam0" / "data" / name).string(), img))
      return InternalError("cannot write frame " + name);
  }
  NV_RETURN_IF_ERROR(WriteAslCameraCsv((mav0 / "cam0" / "data.csv").string(), d.frame_stamps_ns));
  if (o.write_calibration) {
    CameraCalibration calib;
    calib.camera = d.camera;
    calib.T_imu_cam = d.T_imu_cam;
    calib.time_offset_s = d.time_offset_s;
    calib.topic = "/cam0/image_raw";
    NV_RETURN_IF_ERROR(
        WriteKalibrCamchain((fs::path(root) / "kalibr_imucam_chain.yaml").string(), calib));
  }
  return d;
}

}  // namespace nerfvins::map::testing
