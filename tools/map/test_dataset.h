// A tiny ASL/EuRoC dataset for the map tool's tests: a smooth analytic IMU
// trajectory (yawing while moving along x), ground truth at 200 Hz, IMU
// samples, camera frames of seeded random texture (each frame distinct) and
// a Kalibr camchain with a non-trivial T_imu_cam and time offset.
// Deterministic.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::map::testing {

struct TinyDatasetOptions {
  int frames = 60;        ///< camera frames
  double rate_hz = 20.0;  ///< camera rate
  int width = 128, height = 96;
  double time_offset_s = 0.003;  ///< Kalibr timeshift_cam_imu
  bool write_groundtruth = true;
  bool write_calibration = true;
};

struct TinyDataset {
  std::string root;
  Camera camera;
  SE3d T_imu_cam;
  double time_offset_s = 0.0;
  std::vector<int64_t> frame_stamps_ns;  ///< t_cam
  int64_t t0_ns = 0;                     ///< trajectory start
};

/// The analytic IMU pose at t_ns (defined for every t).
SE3d TinyTrajectory(int64_t t_ns, int64_t t0_ns);

Result<TinyDataset> WriteTinyDataset(const std::string& root,
                                     const TinyDatasetOptions& options = {});

}  // namespace nerfvins::map::testing
