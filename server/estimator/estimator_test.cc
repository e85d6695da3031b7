// The Estimator class: bad input, prediction, map updates, online calibration.
#include "server/estimator/estimator.h"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "server/estimator/synthetic.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

Mat15 InitialCovariance() {
  Vec15 s;
  s << 0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.002, 0.002, 0.002, 0.03, 0.03, 0.03;
  return s.cwiseProduct(s).asDiagonal();
}

std::unique_ptr<Estimator> MakeEstimator(const SyntheticDataset& d,
                                         const EstimatorOptions& o = EstimatorOptions()) {
  auto e = Estimator::Create(o, d.calibration, d.noise);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  return e.ok() ? std::move(e).value() : nullptr;
}

// ---- bad input ----------------------------------------------------------------

class BadInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    SyntheticOptions so;
    so.duration_s = 3.0;
    data_ = Synthesize(so);
    est_ = MakeEstimator(data_);
    ASSERT_NE(est_, nullptr);
  }
  SyntheticDataset data_;
  std::unique_ptr<Estimator> est_;
};

TEST_F(BadInputTest, NonFiniteImuIsAnError) {
  ImuSample s = data_.imu[0];
  ASSERT_TRUE(est_->AddImu(s).ok());
  ImuSample nan = data_.imu[1];
  nan.gyro.y() = std::numeric_limits<double>::quiet_NaN();
  Status st = est_->AddImu(nan);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("not finite"), std::string::npos) << st.message();
  ImuSample inf = data_.imu[1];
  inf.accel.z() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(est_->AddImu(inf).code(), StatusCode::kInvalidArgument);
  // The rejected samples were not buffered: the next good one is accepted.
  EXPECT_TRUE(est_->AddImu(data_.imu[1]).ok());
}

TEST_F(BadInputTest, DuplicateAndBackwardImuStampsNameBothStamps) {
  ASSERT_TRUE(est_->AddImu(data_.imu[0]).ok());
  ASSERT_TRUE(est_->AddImu(data_.imu[1]).ok());
  Status dup = est_->AddImu(data_.imu[1]);
  EXPECT_EQ(dup.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(dup.message().find(std::to_string(data_.imu[1].t_ns)), std::string::npos);
  EXPECT_NE(dup.message().find("duplicates"), std::string::npos) << dup.message();
  Status back = est_->AddImu(data_.imu[0]);
  EXPECT_EQ(back.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(back.message().find(std::to_string(data_.imu[0].t_ns)), std::string::npos);
  EXPECT_NE(back.message().find(std::to_string(data_.imu[1].t_ns)), std::string::npos);
}

TEST_F(BadInputTest, ImuGapAboveLimitResetsTheFilter) {
  ASSERT_TRUE(est_->InitializeFromState(data_.imu[0].t_ns, ImuState{}).ok());
  ASSERT_TRUE(est_->AddImu(data_.imu[0]).ok());
  ASSERT_TRUE(est_->initialized());
  ImuSample late = data_.imu[1];
  late.t_ns = data_.imu[0].t_ns + 1'500'000'000;  // 1.5 s later
  Status st = est_->AddImu(late);
  EXPECT_EQ(st.code(), StatusCode::kDataLoss);
  EXPECT_NE(st.message().find("max_imu_gap_s"), std::string::npos) << st.message();
  EXPECT_FALSE(est_->initialized());
  EXPECT_EQ(est_->tracking_state(), TrackingState::kInitializing);
  // A configurable limit.
  EstimatorOptions o;
  o.propagator.max_imu_gap_s = 2.0;
  auto e2 = MakeEstimator(data_, o);
  ASSERT_TRUE(e2->AddImu(data_.imu[0]).ok());
  EXPECT_TRUE(e2->AddImu(late).ok());
}

TEST_F(BadInputTest, BadImagesAreErrors) {
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(est_->AddImu(data_.imu[i]).ok());
  const int64_t t = data_.imu[10].t_ns;
  const Camera& c = data_.calibration.camera;
  // Empty.
  auto r = est_->AddImage(t, cv::Mat());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("empty"), std::string::npos);
  // Wrong size names both sizes.
  r = est_->AddImage(t, cv::Mat(c.height() + 1, c.width(), CV_8UC1, cv::Scalar(0)));
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("424x241"), std::string::npos) << r.status().message();
  EXPECT_NE(r.status().message().find("424x240"), std::string::npos) << r.status().message();
  // Wrong type.
  r = est_->AddImage(t, cv::Mat(c.height(), c.width(), CV_32FC1, cv::Scalar(0)));
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  // A good image, then a duplicate and a backward stamp.
  cv::Mat img(c.height(), c.width(), CV_8UC1);
  cv::randu(img, 0, 255);
  auto ok = est_->AddImage(t, img);
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->tracking, TrackingState::kInitializing);
  r = est_->AddImage(t, img);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("equal to the previous image stamp"), std::string::npos);
  r = est_->AddImage(t - 1000, img);
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("before the previous image stamp"), std::string::npos);
}

TEST_F(BadInputTest, ImagesWithoutImuAreReportedNotFatal) {
  ASSERT_TRUE(est_->InitializeFromState(data_.imu[0].t_ns, ImuState{}).ok());
  ASSERT_TRUE(est_->AddImu(data_.imu[0]).ok());
  ASSERT_TRUE(est_->AddImu(data_.imu[1]).ok());
  // An image far after the last IMU sample: OUT_OF_RANGE naming the times.
  auto r = est_->AddFeatureObservations(data_.imu[100].t_ns, {});
  EXPECT_EQ(r.status().code(), StatusCode::kOutOfRange) << r.status().ToString();
  EXPECT_FALSE(est_->PredictAt(data_.imu[100].t_ns).ok());
  EXPECT_EQ(est_->PredictAt(data_.imu[0].t_ns - 1'000'000).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(EstimatorCreateTest, RejectsInvalidOptionsAndNoise) {
  SyntheticOptions so;
  so.duration_s = 1.0;
  const SyntheticDataset d = Synthesize(so);
  EstimatorOptions o;
  o.state.max_clones = 1;
  auto e = Estimator::Create(o, d.calibration, d.noise);
  EXPECT_EQ(e.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(e.status().message().find("state.max_clones"), std::string::npos);
  ImuNoise bad = d.noise;
  bad.gyro_noise_density = 0.0;
  e = Estimator::Create(EstimatorOptions(), d.calibration, bad);
  EXPECT_NE(e.status().message().find("gyroscope_noise_density"), std::string::npos);
  EXPECT_EQ(Estimator::Create(EstimatorOptions(), CameraCalibration(), d.noise).status().code(),
            StatusCode::kInvalidArgument);
}

// ---- prediction ------------------------------------------------------------------

TEST(EstimatorTest, PredictAtFollowsTheImuBetweenImages) {
  SyntheticOptions so;
  so.duration_s = 5.0;
  const SyntheticDataset d = Synthesize(so);
  auto est = MakeEstimator(d);
  const GroundTruthState& g0 = d.imu_truth[0];
  ImuState x;
  x.R_world_imu = g0.T_world_imu.R();
  x.p_world_imu = g0.T_world_imu.p();
  x.v_world_imu = g0.v_world_imu;
  x.bias_gyro = g0.bias_gyro;
  x.bias_accel = g0.bias_accel;
  EXPECT_EQ(est->PredictAt(g0.t_ns).status().code(), StatusCode::kFailedPrecondition);
  ASSERT_TRUE(est->InitializeFromState(g0.t_ns, x).ok());
  size_t i = 0;
  double max_err = 0;
  for (const SyntheticFrame& f : d.frames) {
    while (i < d.imu.size() && d.imu[i].t_ns <= f.t_ns) ASSERT_TRUE(est->AddImu(d.imu[i++]).ok());
    if (i < d.imu.size()) {
      ASSERT_TRUE(est->AddImu(d.imu[i++]).ok());
    }
    auto out = est->AddFeatureObservations(f.t_ns, f.features);
    ASSERT_TRUE(out.ok());
    // Truth at the image (an IMU stamp by construction).
    size_t ti = 0;
    while (d.imu_truth[ti].t_ns < f.t_ns) ++ti;
    const Vec3 err_now = out->T_world_imu.p() - d.imu_truth[ti].T_world_imu.p();
    // Predict 3 IMU samples ahead (buffered) and compare with the truth: the
    // error may only grow by the IMU-only drift of 15 ms.
    for (size_t k = i; k < i + 3 && k < d.imu.size(); ++k) ASSERT_TRUE(est->AddImu(d.imu[k]).ok());
    const size_t ahead = std::min(i + 2, d.imu.size() - 1);
    auto p = est->PredictAt(d.imu[ahead].t_ns);
    ASSERT_TRUE(p.ok()) << p.status().ToString();
    const Vec3 err_ahead = p->T_world_imu.p() - d.imu_truth[ahead].T_world_imu.p();
    max_err = std::max(max_err, (err_ahead - err_now).norm());
    i = std::min(i + 3, d.imu.size());
  }
  EXPECT_LT(max_err, 0.002);
}

// ---- map updates -----------------------------------------------------------------

// Rendered-view bearings of the frame's features from the true camera pose
// shifted 10 cm along the camera x axis (the NeRF-VINS virtual stereo).
std::vector<MapBearing> RenderedViews(const SyntheticDataset& d, const SyntheticFrame& f,
                                      int max_count, bool use_track, std::mt19937_64* rng) {
  std::normal_distribution<double> n01(0, 1);
  const double sig = 1.0 / d.options.focal_px;
  const SE3d T_wr = f.T_world_imu * d.calibration.T_imu_cam * SE3d::Translation(Vec3(0.1, 0, 0));
  std::vector<MapBearing> obs;
  for (const FeatureMeasurement& m : f.features) {
    if (static_cast<int>(obs.size()) >= max_count) break;
    const Vec3 pr = T_wr.inverse() * d.landmarks.at(m.id);
    if (pr.z() < 0.2) continue;
    MapBearing mo;
    mo.feature_id = use_track ? m.id : 0;
    mo.live_xy = m.xy;
    mo.has_live_xy = true;
    mo.view.T_world_cam = T_wr;
    mo.view.z = Vec2(pr.x() / pr.z() + sig * n01(*rng), pr.y() / pr.z() + sig * n01(*rng));
    mo.view.cov = Mat2::Identity() * sig * sig;
    obs.push_back(mo);
  }
  return obs;
}

double MaxOverSecondHalf(const std::vector<double>& v) {
  double m = 0;
  for (size_t i = v.size() / 2; i < v.size(); ++i) m = std::max(m, v[i]);
  return m;
}

TEST(MapUpdateTest, FixedPoseObservationsBoundTheDrift) {
  SyntheticOptions so;
  so.duration_s = 40.0;
  for (uint64_t seed : {1, 2}) {
    so.seed = seed;
    const SyntheticDataset d = Synthesize(so);
    std::mt19937_64 rng(seed);
    MapUpdateReport total;
    auto hook = [&](Estimator* e, const SyntheticFrame& f, size_t j) -> Status {
      if (j % 3 != 0) return Status::Ok();
      MapMeasurements m;
      m.bearings = RenderedViews(d, f, 20, true, &rng);
      NV_ASSIGN_OR_RETURN(MapUpdateReport r, e->ApplyMapMeasurements(f.t_ns, m));
      total.attached += r.attached;
      total.slam_applied += r.slam_applied;
      total.rejected += r.rejected;
      return Status::Ok();
    };
    auto vio = RunOnSynthetic(d, EstimatorOptions(), InitialCovariance(), 100 + seed);
    auto map = RunOnSynthetic(d, EstimatorOptions(), InitialCovariance(), 100 + seed, hook);
    ASSERT_TRUE(vio.ok() && map.ok());
    const double vio_err = MaxOverSecondHalf(vio->error_position_m);
    const double map_err = MaxOverSecondHalf(map->error_position_m);
    std::printf(
        "seed %d: max position error over the second half: VIO %.3f m, with map %.3f m "
        "(attached %d, slam %d, rejected %d), NEES with map %.2f / %.2f\n",
        static_cast<int>(seed), vio_err, map_err, total.attached, total.slam_applied,
        total.rejected, map->mean_nees_position, map->mean_nees_orientation);
    EXPECT_GT(total.attached + total.slam_applied, 1000);
    EXPECT_LT(map_err, 0.03);
    EXPECT_LT(map_err, 0.5 * vio_err);
    EXPECT_LT(map->mean_nees_position, 10.0);
  }
}

TEST(MapUpdateTest, UntrackedPointsWithRenderedViewsAreUsedAtOnce) {
  SyntheticOptions so;
  so.duration_s = 20.0;
  const SyntheticDataset d = Synthesize(so);
  std::mt19937_64 rng(5);
  int used = 0;
  auto hook = [&](Estimator* e, const SyntheticFrame& f, size_t j) -> Status {
    if (j % 2 != 0) return Status::Ok();
    // Two rendered views per point (10 cm either side), no track ids.
    std::vector<MapBearing> obs = RenderedViews(d, f, 15, false, &rng);
    const SE3d T_wl = f.T_world_imu * d.calibration.T_imu_cam * SE3d::Translation(Vec3(-0.1, 0, 0));
    const size_t n = obs.size();
    for (size_t k = 0; k < n; ++k) {
      obs[k].point_key = static_cast<int>(k) + 1;
      MapBearing o2 = obs[k];
      const Vec3 pr = T_wl.inverse() * d.landmarks.at(f.features[k].id);
      o2.view.T_world_cam = T_wl;
      o2.view.z = Vec2(pr.x() / pr.z(), pr.y() / pr.z());
      obs.push_back(o2);
    }
    MapMeasurements m;
    m.bearings = obs;
    NV_ASSIGN_OR_RETURN(MapUpdateReport r, e->ApplyMapMeasurements(f.t_ns, m));
    used += r.immediate_used;
    return Status::Ok();
  };
  auto run = RunOnSynthetic(d, EstimatorOptions(), InitialCovariance(), 7, hook);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  EXPECT_GT(used, 1000);
  EXPECT_LT(MaxOverSecondHalf(run->error_position_m), 0.03);
}

TEST(MapUpdateTest, KnownMapPointsBoundTheDrift) {
  SyntheticOptions so;
  so.duration_s = 30.0;
  const SyntheticDataset d = Synthesize(so);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> n01(0, 1);
  int used = 0;
  auto hook = [&](Estimator* e, const SyntheticFrame& f, size_t j) -> Status {
    if (j % 3 != 0) return Status::Ok();
    std::vector<MapPoint> obs;
    for (size_t k = 0; k < f.features.size() && obs.size() < 15; ++k) {
      MapPoint o;
      o.p_world = d.landmarks.at(f.features[k].id) + 0.01 * Vec3(n01(rng), n01(rng), n01(rng));
      o.cov_p_world = Mat3::Identity() * 1e-4;
      o.live_xy = f.features[k].xy;
      o.cov_xy = Mat2::Identity() * std::pow(1.0 / so.focal_px, 2);
      obs.push_back(o);
    }
    MapMeasurements m;
    m.points = obs;
    NV_ASSIGN_OR_RETURN(MapUpdateReport r, e->ApplyMapMeasurements(f.t_ns, m));
    used += r.points_used;
    return Status::Ok();
  };
  auto run = RunOnSynthetic(d, EstimatorOptions(), InitialCovariance(), 3, hook);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  EXPECT_GT(used, 1000);
  EXPECT_LT(MaxOverSecondHalf(run->error_position_m), 0.03);
  EXPECT_LT(run->mean_nees_position, 10.0);
}

TEST(MapUpdateTest, ErrorsForUnknownClonesAndBadInput) {
  SyntheticOptions so;
  so.duration_s = 2.0;
  const SyntheticDataset d = Synthesize(so);
  auto est = MakeEstimator(d);
  EXPECT_EQ(est->ApplyMapMeasurements(0, {}).status().code(), StatusCode::kFailedPrecondition);
  MapObservations raw;
  raw.rendered_camera = d.calibration.camera;
  EXPECT_EQ(est->ApplyMapObservations(raw, {}).status().code(), StatusCode::kFailedPrecondition)
      << "the map update is not enabled";
  MapUpdateOptions bad_options;
  bad_options.sigma_px = -1.0;
  const Status rejected = est->EnableMapUpdate(bad_options);
  EXPECT_EQ(rejected.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(rejected.message().find("map.sigma_px"), std::string::npos) << rejected.message();
  ASSERT_TRUE(est->EnableMapUpdate(MapUpdateOptions()).ok());
  EXPECT_EQ(est->ApplyMapObservations(raw, {}).status().code(), StatusCode::kFailedPrecondition)
      << "not initialized";
  ImuState x;
  x.R_world_imu = d.imu_truth[0].T_world_imu.R();
  x.p_world_imu = d.imu_truth[0].T_world_imu.p();
  x.v_world_imu = d.imu_truth[0].v_world_imu;
  ASSERT_TRUE(est->InitializeFromState(d.imu[0].t_ns, x).ok());
  for (size_t i = 0; i < 5; ++i) ASSERT_TRUE(est->AddImu(d.imu[i]).ok());
  ASSERT_TRUE(est->AddFeatureObservations(d.frames[0].t_ns, d.frames[0].features).ok());
  EXPECT_EQ(est->ApplyMapMeasurements(d.frames[0].t_ns + 1, {}).status().code(),
            StatusCode::kNotFound);
  raw.clone_t_ns = d.frames[0].t_ns + 1;
  EXPECT_EQ(est->ApplyMapObservations(raw, {}).status().code(), StatusCode::kNotFound);
  raw.clone_t_ns = d.frames[0].t_ns;
  raw.rendered_camera = Camera();
  EXPECT_EQ(est->ApplyMapObservations(raw, {}).status().code(), StatusCode::kInvalidArgument)
      << "a rendered camera without a size";
  MapMeasurements bad;
  bad.bearings.emplace_back();
  bad.bearings[0].view.cov = -Mat2::Identity();
  EXPECT_EQ(est->ApplyMapMeasurements(d.frames[0].t_ns, bad).status().code(),
            StatusCode::kInvalidArgument);
  MapMeasurements bad_point;
  bad_point.points.emplace_back();
  bad_point.points[0].p_world.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(est->ApplyMapMeasurements(d.frames[0].t_ns, bad_point).status().code(),
            StatusCode::kInvalidArgument);
  MapMeasurements none;  // no track, no live coordinate
  none.bearings.emplace_back();
  auto r = est->ApplyMapMeasurements(d.frames[0].t_ns, none);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->dropped, 1);
  EXPECT_TRUE(r->bearings_applied) << "offered and reached the filter (nothing to use)";
  ASSERT_TRUE(est->CloneCameraPose(d.frames[0].t_ns).ok());
  EXPECT_TRUE(est->HasClone(d.frames[0].t_ns));
  EXPECT_EQ(est->CloneStamps().size(), 1u);
}

// ---- online calibration ------------------------------------------------------------

TEST(CalibrationTest, OnlineExtrinsicsAndTimeOffsetConverge) {
  SyntheticOptions so;
  so.duration_s = 30.0;
  SyntheticDataset d = Synthesize(so);
  const SE3d T_true = d.calibration.T_imu_cam;
  // Start from a wrong calibration.
  d.calibration.T_imu_cam =
      T_true * SE3d(ExpQuat(Vec3(0.01, -0.008, 0.006)), Vec3(0.015, -0.01, 0.012));
  d.calibration.time_offset_s = 0.004;
  EstimatorOptions o;
  o.state.calibrate_extrinsics = true;
  o.state.calibrate_time_offset = true;
  o.state.sigma_extrinsic_rotation_rad = 0.02;
  o.state.sigma_extrinsic_translation_m = 0.03;
  o.state.sigma_time_offset_s = 0.01;
  double rot_err = 0, trans_err = 0, td = 0;
  auto hook = [&](Estimator* e, const SyntheticFrame&, size_t) -> Status {
    rot_err = LogSO3(T_true.R().transpose() * e->state().R_imu_cam).norm();
    trans_err = (T_true.p() - e->state().p_imu_cam).norm();
    td = e->state().time_offset_s;
    return Status::Ok();
  };
  auto run = RunOnSynthetic(d, o, InitialCovariance(), 11, hook);
  ASSERT_TRUE(run.ok()) << run.status().ToString();
  std::printf(
      "extrinsic rotation error %.4f rad (from 0.0143), translation %.4f m (from 0.0212), "
      "time offset %.5f s (from 0.004)\n",
      rot_err, trans_err, td);
  EXPECT_LT(rot_err, 0.005);
  EXPECT_LT(trans_err, 0.01);
  EXPECT_LT(std::fabs(td), 0.001);
  EXPECT_LT(MaxOverSecondHalf(run->error_position_m), 0.3);
}

}  // namespace
}  // namespace nerfvins::estimator
