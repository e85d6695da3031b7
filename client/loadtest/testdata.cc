#include "client/loadtest/testdata.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "server/sensor/io.h"

namespace nerfvins::client::loadtest {

namespace fs = std::filesystem;

Status WriteSyntheticAslDataset(const std::string& dir,
                                const service::testing::SyntheticStreamOptions& options) {
  const service::testing::SyntheticStream s = service::testing::MakeSyntheticStream(options);
  const fs::path root(dir);
  std::error_code ec;
  fs::create_directories(root / "mav0" / "cam0" / "data", ec);
  if (ec)
    return InternalError("cannot create " + (root / "mav0" / "cam0" / "data").string() + ": " +
                         ec.message());
  NV_RETURN_IF_ERROR(WriteAslImuCsv((root / "mav0" / "imu0" / "data.csv").string(), s.imu));
  NV_RETURN_IF_ERROR(
      WriteAslCameraCsv((root / "mav0" / "cam0" / "data.csv").string(), s.frame_t_ns));
  for (int64_t t : s.frame_t_ns) {
    const std::string path =
        (root / "mav0" / "cam0" / "data" / (std::to_string(t) + ".png")).string();
    if (!cv::imwrite(path, s.image)) return InternalError("cannot write " + path);
  }
  // At rest: the same state at every IMU stamp.
  std::vector<GroundTruthState> gt;
  gt.reserve(s.imu.size());
  for (const ImuSample& x : s.imu) {
    GroundTruthState g;
    g.t_ns = x.t_ns;
    g.T_world_imu = s.initial_state.T_world_imu;
    gt.push_back(g);
  }
  NV_RETURN_IF_ERROR(WriteAslGroundTruthCsv(
      (root / "mav0" / "state_groundtruth_estimate0" / "data.csv").string(), gt));
  NV_RETURN_IF_ERROR(
      WriteKalibrCamchain((root / "kalibr_imucam_chain.yaml").string(), s.calibration));
  NV_RETURN_IF_ERROR(WriteKalibrImu((root / "kalibr_imu_chain.yaml").string(), s.noise));
  return Status::Ok();
}

}  // namespace nerfvins::client::loadtest
