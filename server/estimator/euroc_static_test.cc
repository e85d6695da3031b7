// Real data: the first 4.7 s of EuRoC V1_01 (the MAV sits still on the
// ground, motors running). Static initialization must succeed within 2 s of
// data, and the position must then stay within 2 cm of where it started.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "server/estimator/estimator.h"
#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

TEST(EurocStaticTest, InitializesAndHoldsStill) {
  NV_REQUIRE_SHARED(dataset, "data/euroc_v1_01_start");
  NV_REQUIRE_SHARED(camchain, "data/calib/euroc/kalibr_imucam_chain.yaml");
  NV_REQUIRE_SHARED(imu_yaml, "data/calib/euroc/kalibr_imu_chain.yaml");
  auto data = ReadAslDataset(dataset);
  ASSERT_TRUE(data.ok()) << data.status().ToString();
  auto calib = ReadKalibrCamchain(camchain);
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  auto noise = ReadKalibrImu(imu_yaml);
  ASSERT_TRUE(noise.ok()) << noise.status().ToString();
  auto options = LoadEstimatorOptions(testkit::SourceDir() + "/config/estimator/euroc.yaml");
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  auto est = Estimator::Create(*options, *calib, *noise);
  ASSERT_TRUE(est.ok()) << est.status().ToString();

  const int64_t t_first = data->cam0.front().t_ns;
  const int64_t td_ns = static_cast<int64_t>(std::llround(calib->time_offset_s * 1e9));
  size_t imu_i = 0;
  std::optional<int64_t> t_init;
  std::optional<Vec3> p_start;
  double max_dev = 0;
  int frames_after_init = 0;
  for (const ImageRecord& rec : data->cam0) {
    const int64_t t_imu = rec.t_ns + td_ns;
    while (imu_i < data->imu.size()) {
      ASSERT_TRUE((*est)->AddImu(data->imu[imu_i]).ok());
      const bool reached = data->imu[imu_i].t_ns >= t_imu;
      ++imu_i;
      if (reached) break;
    }
    const cv::Mat img = cv::imread(rec.path, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(img.empty()) << rec.path;
    auto out = (*est)->AddImage(rec.t_ns, img);
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    if (out->tracking == TrackingState::kInitializing) continue;
    if (!t_init) {
      t_init = rec.t_ns;
      p_start = out->T_world_imu.p();
      continue;
    }
    ++frames_after_init;
    max_dev = std::max(max_dev, (out->T_world_imu.p() - *p_start).norm());
  }
  ASSERT_TRUE(t_init.has_value()) << "static initialization never succeeded";
  const double t_to_init = static_cast<double>(*t_init - t_first) * 1e-9;
  std::printf("initialized after %.2f s; max deviation over %d frames: %.4f m\n", t_to_init,
              frames_after_init, max_dev);
  EXPECT_LE(t_to_init, 2.0);
  EXPECT_GT(frames_after_init, 40);
  EXPECT_LT(max_dev, 0.02);
}

}  // namespace
}  // namespace nerfvins::estimator
