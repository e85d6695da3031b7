// Readers and writers for the formats users already have:
//  * Kalibr camchain YAML (raw Kalibr, or the "%YAML:1.0" OpenVINS layout) and
//    Kalibr IMU YAML;
//  * EuRoC / ASL dataset folders (mav0/imu0, mav0/cam0, ground truth);
//  * TUM trajectories, optionally with the 12 ov_eval covariance columns.
//
// Every reader returns a Status whose message names the file, the line (for
// CSV/TUM) and the field that was wrong. Nothing here aborts or throws.
//
// Common rules (implementation: kalibr_io.cc, asl_io.cc, tum_io.cc):
//  * "<file>:<line>: <field>: <what>" messages; a missing file is NotFound
//    naming the path; a 0-byte / whitespace-only file is InvalidArgument
//    ("file is empty"); a header-only CSV or comment-only TUM file is valid
//    and gives an empty vector (so empty writes round-trip).
//  * CSV/TUM: LF or CRLF, blank lines and '#' comment lines skipped, blanks
//    around fields ignored; exact column counts; timestamps strictly
//    increasing (a duplicate or backward stamp is an error naming both
//    lines); every number finite (errors name the line and column);
//    quaternions within 1e-2 of unit norm (then normalized).
//  * Writers validate their input (finite, strictly increasing stamps) so
//    they never write a file their reader rejects, create missing parent
//    folders, and print doubles with %.17g (TUM times with %.9f) so values
//    read back bit-exactly.
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/sensor/types.h"

namespace nerfvins {

// ---- Kalibr -------------------------------------------------------------

/// Reads camera `cam_name` (default "cam0") of a Kalibr camchain(-imucam) YAML.
/// Accepts pinhole + radtan | equidistant | none. T_cam_imu in the file is
/// inverted to T_imu_cam.
/// Required keys: camera_model (pinhole), distortion_model, distortion_coeffs
/// (optional or [] for none), intrinsics [fu fv pu pv], resolution [w h], and
/// T_cam_imu or (OpenVINS layout) T_imu_cam; both given must agree. Optional:
/// timeshift_cam_imu (default 0), rostopic. The rotation block must be
/// orthonormal within 1e-3 (Frobenius of R^T R - I) with det > 0, and is
/// re-orthonormalized. A leading OpenCV "%YAML:1.0" directive is accepted.
/// Other keys (cam_overlaps, ...) are ignored.
Result<CameraCalibration> ReadKalibrCamchain(const std::string& path,
                                             const std::string& cam_name = "cam0");
/// Reads imu0 of a Kalibr IMU YAML (noise densities, random walks, rate).
/// Also accepts Kalibr's flat input imu.yaml (the keys at the top level).
/// Noise values must be >= 0, update_rate > 0; other keys are ignored.
Result<ImuNoise> ReadKalibrImu(const std::string& path);

/// Writes a Kalibr camchain YAML (raw Kalibr layout) for one camera.
Status WriteKalibrCamchain(const std::string& path, const CameraCalibration& calib);
/// Writes a Kalibr IMU YAML.
Status WriteKalibrImu(const std::string& path, const ImuNoise& noise,
                      const std::string& topic = "/imu0");

// ---- EuRoC / ASL ----------------------------------------------------------

struct AslDataset {
  std::string root;                           ///< the folder that holds mav0/
  std::vector<ImuSample> imu;                 ///< mav0/imu0/data.csv, sorted by time
  std::vector<ImageRecord> cam0;              ///< mav0/cam0/data.csv, sorted by time
  std::vector<GroundTruthState> groundtruth;  ///< may be empty
};

struct AslReadOptions {
  bool read_groundtruth = true;  ///< mav0/state_groundtruth_estimate0/data.csv if present
  bool check_images_exist = true;
};

/// Reads an ASL folder. `root` may be the folder containing mav0/ or mav0/ itself.
/// imu0 and cam0 are required; a missing image (with check_images_exist) is
/// NotFound naming the cam0 data.csv line and the image path.
Result<AslDataset> ReadAslDataset(const std::string& root, const AslReadOptions& options = {});

Result<std::vector<ImuSample>> ReadAslImuCsv(const std::string& path);
Result<std::vector<ImageRecord>> ReadAslCameraCsv(const std::string& path,
                                                  const std::string& image_dir);
Result<std::vector<GroundTruthState>> ReadAslGroundTruthCsv(const std::string& path);

Status WriteAslImuCsv(const std::string& path, const std::vector<ImuSample>& imu);
/// Writes data.csv with `<t_ns>,<t_ns>.png` rows (images are written by the caller).
Status WriteAslCameraCsv(const std::string& path, const std::vector<int64_t>& stamps_ns);
Status WriteAslGroundTruthCsv(const std::string& path, const std::vector<GroundTruthState>& gt);

// ---- TUM ------------------------------------------------------------------

/// Reads "t tx ty tz qx qy qz qw [12 covariance terms]" lines; '#' comments.
Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path);
/// Writes TUM; covariance columns are written when every pose has them.
Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses);

/// Reads either a TUM file or an ASL ground-truth CSV (by sniffing), as poses.
Result<std::vector<StampedPose>> ReadTrajectoryAnyFormat(const std::string& path);

/// A similarity in the TUM pose order with an optional scale:
/// "x y z qx qy qz qw [s]" (blank-separated; the quaternion unit within
/// 1e-3, then normalized; s > 0, default 1). "identity" is the identity.
/// INVALID_ARGUMENT naming what is wrong.
Result<Sim3d> ParseSim3dText(const std::string& text);
/// ParseSim3dText of `arg`, or, when `arg` names an existing file, of its
/// first line that is neither blank nor a '#' comment (errors name the file).
Result<Sim3d> ReadSim3dArgument(const std::string& arg);

}  // namespace nerfvins
