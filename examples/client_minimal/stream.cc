// nerfvins-example-stream: one localization session through the client
// library (nerfvins/client.h, NerfVins::client), the way an AR app streams:
// open a session with the device's calibration, push IMU samples and JPEG
// frames, receive a pose per processed frame on a callback, close.
//
// The sensor data is made up so the example runs anywhere: a device at rest
// 1.2 m above the floor of the world frame, IMU at 200 Hz (gyro 0, specific
// force +g along imu z), a 320x240 pinhole camera looking along imu x at a
// wall of random grey blobs, 10 frames per second. The session starts from
// that known state (SessionOptions::initial_state) and asks for every frame
// to be processed (lossless), so each frame gets a pose.
//
//   nerfvins-example-stream [--token TOKEN] [--timeout SECONDS] [--seconds S] HOST:PORT
//
// Prints one line per pose and a summary. Exit codes: 0 when the session ended
// cleanly, 1 when the server cannot be reached or ended the session with an
// error (the status is printed), 2 for bad arguments.
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "nerfvins/client.h"

namespace {

namespace nvc = nerfvins::client;
using nerfvins::Mat3;
using nerfvins::Quat;
using nerfvins::SE3d;
using nerfvins::Vec3;

void Usage(FILE* out) {
  std::fprintf(out,
               "usage: nerfvins-example-stream [--token TOKEN] [--timeout SECONDS] [--seconds S] "
               "HOST:PORT\n"
               "Streams S seconds (default 2, at most 60) of a still device looking at a "
               "textured wall to a nerfvins-server and prints the poses (plaintext gRPC).\n");
}

/// Reads a number in (0, max] from `text`; false if it is not one.
bool ParsePositive(const std::string& text, double max, double* out) {
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && *out > 0 && *out <= max;
}

constexpr int kWidth = 320, kHeight = 240;
constexpr double kImuRateHz = 200.0, kCamRateHz = 10.0;

/// The device's calibration: pinhole camera, optical axis along imu x
/// (cam z = imu x, cam x = -imu y, cam y = -imu z), 2 cm in front of the IMU.
nerfvins::Result<nerfvins::CameraCalibration> Calibration() {
  nerfvins::CameraCalibration c;
  const double f = 0.8 * kWidth;
  NV_ASSIGN_OR_RETURN(c.camera, nerfvins::Camera::Create(
                                    kWidth, kHeight, f, f, 0.5 * (kWidth - 1), 0.5 * (kHeight - 1),
                                    nerfvins::DistortionModel::kNone, nerfvins::Vec4::Zero()));
  Mat3 R_imu_cam;
  R_imu_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  c.T_imu_cam = SE3d(R_imu_cam, Vec3(0.02, 0.0, 0.01));
  c.time_offset_s = 0.0;
  return c;
}

/// IMU noise of a consumer MEMS IMU (Kalibr units).
nerfvins::ImuNoise Noise() {
  nerfvins::ImuNoise n;
  n.gyro_noise_density = 1.7e-4;
  n.gyro_random_walk = 2.0e-5;
  n.accel_noise_density = 2.0e-3;
  n.accel_random_walk = 3.0e-3;
  n.rate_hz = kImuRateHz;
  return n;
}

/// Random grey values on a 4-pixel lattice, interpolated bilinearly (fixed
/// seed): a blob texture in which the tracker finds its 200 corners.
std::vector<uint8_t> WallImage() {
  constexpr int kStep = 4;
  constexpr int kLw = kWidth / kStep + 2, kLh = kHeight / kStep + 2;
  std::mt19937 rng(7);
  std::vector<double> lattice(kLw * kLh);
  for (double& x : lattice) x = static_cast<double>(rng() % 256);
  std::vector<uint8_t> img(kWidth * kHeight);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const int i = u / kStep, j = v / kStep;
      const double a = static_cast<double>(u % kStep) / kStep;
      const double b = static_cast<double>(v % kStep) / kStep;
      const double top = (1 - a) * lattice[j * kLw + i] + a * lattice[j * kLw + i + 1];
      const double bottom =
          (1 - a) * lattice[(j + 1) * kLw + i] + a * lattice[(j + 1) * kLw + i + 1];
      img[v * kWidth + u] = static_cast<uint8_t>((1 - b) * top + b * bottom + 0.5);
    }
  }
  return img;
}

}  // namespace

int main(int argc, char** argv) {
  nvc::ConnectOptions co;
  co.address.clear();
  double timeout_s = 10.0, seconds = 2.0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else if ((arg == "--token" || arg == "--timeout" || arg == "--seconds") && i + 1 < argc) {
      const std::string value = argv[++i];
      if (arg == "--token") {
        co.token = value;
      } else if (!ParsePositive(value, arg == "--seconds" ? 60.0 : 3600.0,
                                arg == "--seconds" ? &seconds : &timeout_s)) {
        std::fprintf(stderr, "nerfvins-example-stream: %s must be a number in (0, %s], got '%s'\n",
                     arg.c_str(), arg == "--seconds" ? "60" : "3600", value.c_str());
        return 2;
      }
    } else if (!arg.empty() && arg[0] != '-' && co.address.empty()) {
      co.address = arg;
    } else {
      std::fprintf(stderr, "nerfvins-example-stream: unexpected argument '%s'\n", arg.c_str());
      Usage(stderr);
      return 2;
    }
  }
  if (co.address.empty()) {
    std::fprintf(stderr, "nerfvins-example-stream: HOST:PORT is required\n");
    Usage(stderr);
    return 2;
  }

  co.connect_timeout_s = timeout_s;
  nerfvins::Result<std::unique_ptr<nvc::Client>> client = nvc::Client::Connect(co);
  if (!client.ok()) {
    std::fprintf(stderr, "nerfvins-example-stream: %s\n", client.status().ToString().c_str());
    return 1;
  }

  // The session: calibration, noise, the known initial state, every frame processed.
  nerfvins::Result<nerfvins::CameraCalibration> calibration = Calibration();
  if (!calibration.ok()) {
    std::fprintf(stderr, "nerfvins-example-stream: %s\n", calibration.status().ToString().c_str());
    return 1;
  }
  const int64_t t0_ns = 1'000'000'000;
  const SE3d T_world_imu(Quat::Identity(), Vec3(0.0, 0.0, 1.2));
  nvc::SessionOptions so;
  so.camera = *calibration;
  so.imu_noise = Noise();
  nvc::InitialState init;
  init.t_ns = t0_ns;
  init.T_world_imu = T_world_imu;
  so.initial_state = init;
  so.lossless = true;
  so.client_name = "nerfvins-example-stream";

  // Poses arrive on the session's reader thread.
  std::mutex mu;
  nvc::PoseUpdate last;
  std::atomic<int> tracking{0};
  nvc::SessionCallbacks callbacks;
  callbacks.on_pose = [&](const nvc::PoseUpdate& p) {
    std::lock_guard<std::mutex> lock(mu);
    last = p;
    if (p.tracking == nvc::TrackingState::kTracking) ++tracking;
    const Vec3 p_world = p.T_world_imu.p();
    std::printf("pose t=%lld ns %s p_world_imu=(%.3f, %.3f, %.3f) m features %d latency %.1f ms\n",
                static_cast<long long>(p.t_ns), nvc::TrackingStateName(p.tracking), p_world.x(),
                p_world.y(), p_world.z(), p.num_features, p.latency_ms);
    std::fflush(stdout);
  };
  nerfvins::Result<std::unique_ptr<nvc::Session>> session = (*client)->OpenSession(so, callbacks);
  if (!session.ok()) {
    std::fprintf(stderr, "nerfvins-example-stream: OpenSession failed: %s\n",
                 session.status().ToString().c_str());
    return 1;
  }
  std::printf("session %s (preset %s, server %s)\n", (*session)->info().session_id.c_str(),
              (*session)->info().preset.c_str(), (*session)->info().server_version.c_str());

  // At rest: no rotation rate, the specific force is +g along the (level) imu z.
  const Vec3 accel = T_world_imu.R().transpose() * Vec3(0.0, 0.0, 9.81);
  const int64_t dt_imu = static_cast<int64_t>(1e9 / kImuRateHz);
  const int64_t dt_cam = static_cast<int64_t>(1e9 / kCamRateHz);
  const int64_t t_end = t0_ns + static_cast<int64_t>(seconds * 1e9);
  const std::vector<uint8_t> wall = WallImage();
  nerfvins::Status pushed = nerfvins::Status::Ok();
  int64_t t_imu = t0_ns;
  int frames = 0;
  for (int64_t t_cam = t0_ns + dt_cam; pushed.ok() && t_cam + dt_imu <= t_end; t_cam += dt_cam) {
    // The IMU up to the frame first (the time offset is 0: camera stamps are IMU stamps).
    for (; pushed.ok() && t_imu <= t_cam; t_imu += dt_imu)
      pushed = (*session)->PushImu(nerfvins::ImuSample{t_imu, Vec3::Zero(), accel});
    if (pushed.ok())
      pushed = (*session)->PushImage(t_cam, wall.data(), kWidth, kHeight, 1,
                                     nvc::FrameEncoding::kJpeg, 90);
    if (pushed.ok()) ++frames;
  }
  for (; pushed.ok() && t_imu <= t_end; t_imu += dt_imu)
    pushed = (*session)->PushImu(nerfvins::ImuSample{t_imu, Vec3::Zero(), accel});
  // Close() waits for the server to end the stream: every pose has arrived after it.
  const nerfvins::Status final_status = pushed.ok() ? (*session)->Close("done") : pushed;
  if (!final_status.ok()) {
    std::fprintf(stderr, "nerfvins-example-stream: the session failed: %s\n",
                 final_status.ToString().c_str());
    return 1;
  }
  std::lock_guard<std::mutex> lock(mu);
  const std::optional<nvc::SessionSummary> summary = (*session)->summary();
  std::printf(
      "%d frames sent, %lld poses received (%d tracking); last pose at (%.3f, %.3f, %.3f) m\n",
      frames, static_cast<long long>((*session)->poses_received()), tracking.load(),
      last.T_world_imu.p().x(), last.T_world_imu.p().y(), last.T_world_imu.p().z());
  if (summary) {
    std::printf("session ended (%s): %lld frames processed, %lld dropped\n",
                summary->reason.c_str(), static_cast<long long>(summary->frames_processed),
                static_cast<long long>(summary->frames_dropped));
  }
  return 0;
}
