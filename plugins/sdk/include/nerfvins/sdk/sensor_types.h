// The sensor types that the server, the tools and the client library share:
// one IMU reading, the IMU noise model and the camera-IMU calibration. They
// are the vocabulary of the client API (nerfvins/client.h: SessionOptions,
// Session::PushImu) and of the dataset I/O (server/sensor/types.h includes
// this header), so an application and the server use the same definitions.
//
// Time is int64 nanoseconds; IMU quantities are in the IMU frame, SI units.
// Kalibr conventions: t_imu = t_cam + time_offset_s (timeshift_cam_imu).
#pragma once

#include <cstdint>
#include <string>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"

namespace nerfvins {

/// One IMU reading.
struct ImuSample {
  int64_t t_ns = 0;
  Vec3 gyro = Vec3::Zero();   ///< angular velocity of imu wrt world, in imu, rad/s
  Vec3 accel = Vec3::Zero();  ///< specific force a - g, in imu, m/s^2
};

/// Continuous-time IMU noise model (Kalibr conventions).
struct ImuNoise {
  double gyro_noise_density = 0.0;   ///< rad/s/sqrt(Hz)
  double gyro_random_walk = 0.0;     ///< rad/s^2/sqrt(Hz)
  double accel_noise_density = 0.0;  ///< m/s^2/sqrt(Hz)
  double accel_random_walk = 0.0;    ///< m/s^3/sqrt(Hz)
  double rate_hz = 0.0;              ///< nominal sample rate
};

/// A monocular camera rigidly attached to the IMU.
struct CameraCalibration {
  Camera camera;
  SE3d T_imu_cam;            ///< pose of the camera in the IMU frame
  double time_offset_s = 0;  ///< t_imu = t_cam + time_offset_s (Kalibr timeshift_cam_imu)
  std::string topic;         ///< informational (rostopic)
};

}  // namespace nerfvins
