// A small deterministic sensor stream for the service's tests and the
// fuzzer: a device at rest looking at a textured plane. IMU at rest reads
// gyro = 0 and accel = R_world_imu^T (0, 0, g) (specific force); the camera
// sees the same texture in every frame (zero disparity), so the estimator
// runs its whole per-frame pipeline on real images at very low cost.
//
// Not for accuracy tests: there is no motion. Everything is seeded.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "nerfvins/v1/localization.pb.h"
#include "server/sensor/types.h"
#include "server/service/conversions.h"

namespace nerfvins::service::testing {

struct SyntheticStreamOptions {
  int width = 320;
  int height = 240;
  double imu_rate_hz = 200.0;
  double cam_rate_hz = 10.0;
  double duration_s = 3.0;
  int64_t t0_ns = 1'000'000'000;  ///< first IMU stamp
  uint64_t seed = 7;
};

struct SyntheticStream {
  CameraCalibration calibration;
  ImuNoise noise;
  std::vector<ImuSample> imu;
  std::vector<int64_t> frame_t_ns;  ///< camera clock (time offset 0)
  cv::Mat image;                    ///< CV_8UC1, the view of every frame
  InitialStateValue initial_state;  ///< the true state at the first IMU stamp
};

SyntheticStream MakeSyntheticStream(const SyntheticStreamOptions& options = {});

/// A SessionOpen with the stream's calibration (and its initial state).
nerfvins::v1::SessionOpen MakeOpen(const SyntheticStream& s, bool with_initial_state = true);

/// Encodes the stream's image for frame `i` (MONO8, RGB8, JPEG or PNG).
nerfvins::v1::Frame MakeFrame(const SyntheticStream& s, size_t i,
                              nerfvins::v1::Frame::Encoding encoding = nerfvins::v1::Frame::MONO8);

/// The data messages in device order: before each frame, every IMU sample
/// up to its time (in batches of at most `imu_batch`), then the frame; the
/// remaining IMU at the end. No open, no end.
std::vector<nerfvins::v1::ClientMessage> MakeDataMessages(
    const SyntheticStream& s, int imu_batch = 8,
    nerfvins::v1::Frame::Encoding encoding = nerfvins::v1::Frame::MONO8);

}  // namespace nerfvins::service::testing
