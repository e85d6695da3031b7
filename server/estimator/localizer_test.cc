// The Localizer's data path with a fake renderer and descriptor (no plugins):
// one grey conversion per image, the job (clone pose + grey image + the KLT
// features) going to the worker, the worker's observations coming back to the
// estimator's map update on the caller's thread, the schedule
// (every_n_frames, synchronous or the worker thread) and the output composed
// after the map update.
#include "server/estimator/localizer.h"

#include <gtest/gtest.h>

#include <mutex>
#include <opencv2/imgproc.hpp>

#include "tests/testkit/testkit.h"

namespace nerfvins::estimator {
namespace {

constexpr int kW = 320, kH = 240;
constexpr int64_t kT0 = 1'000'000'000;
/// The scene is a plane 2 m in front of the camera: in the view rendered
/// 0.10 m to the right a point lies fx * 0.10 / 2 px further left.
constexpr float kDepth = 2.0f;
constexpr float kDisparityPx = 250.0f * 0.10f / kDepth;

/// What the fakes saw, shared with the test (the worker thread writes it).
struct Seen {
  std::mutex mu;
  std::vector<SE3d> render_poses;
  std::vector<int> live_types;    ///< type of every live image described
  std::vector<double> live_sums;  ///< sum of its pixels
};

class FakeRenderer : public Renderer {
 public:
  FakeRenderer(Seen* seen, cv::Mat texture) : seen_(seen), texture_(std::move(texture)) {}
  std::string name() const override { return "fake"; }
  Status LoadMap(const std::string&) override { return Status::Ok(); }
  Result<RenderedView> Render(const SE3d& T_map_render, const Camera& camera) override {
    {
      std::lock_guard<std::mutex> lock(seen_->mu);
      seen_->render_poses.push_back(T_map_render);
    }
    RenderedView v;
    cv::Mat small;
    cv::resize(texture_, small, cv::Size(camera.width(), camera.height()), 0, 0, cv::INTER_AREA);
    cv::cvtColor(small, v.rgb, cv::COLOR_GRAY2RGB);
    v.depth = cv::Mat(camera.height(), camera.width(), CV_32FC1, cv::Scalar(kDepth));
    v.T_map_rendered = T_map_render;
    v.camera = camera;
    return v;
  }

 private:
  Seen* seen_;
  cv::Mat texture_;
};

/// Keypoints on a fixed grid, one unique binary descriptor per grid index; in
/// the rendered image (the second call of a job) shifted by the disparity of
/// the scene plane: the matches are consistent with the known pose.
class FakeDescriptor : public DescriptorExtractor {
 public:
  explicit FakeDescriptor(Seen* seen) : seen_(seen) {}
  std::string name() const override { return "fakegrid"; }
  Result<FeatureSet> DetectAndDescribe(const cv::Mat& image, const cv::Mat&, int) override {
    // The worker describes the live image first, then the rendered one.
    const float shift = live_next_ ? 0.0f : -kDisparityPx;
    if (live_next_) {
      std::lock_guard<std::mutex> lock(seen_->mu);
      seen_->live_types.push_back(image.type());
      seen_->live_sums.push_back(cv::sum(image)[0]);
    }
    live_next_ = !live_next_;
    FeatureSet f;
    f.norm_type = cv::NORM_HAMMING;
    int i = 0;
    for (int y = 20; y < image.rows - 20; y += 25) {
      for (int x = 20; x < image.cols - 20; x += 25, ++i) {
        f.keypoints.emplace_back(static_cast<float>(x) + shift, static_cast<float>(y), 7.0f);
      }
    }
    f.descriptors = cv::Mat(i, 32, CV_8U, cv::Scalar(0));
    for (int k = 0; k < i; ++k) {
      for (int b = 0; b < 32; ++b) f.descriptors.at<uint8_t>(k, b) = ((k * 37 + b * 11) % 251);
    }
    return f;
  }

 private:
  Seen* seen_;
  bool live_next_ = true;
};

cv::Mat Texture() {
  cv::Mat t(kH, kW, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(t, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(t, t, cv::Size(0, 0), 2.0);
  cv::normalize(t, t, 0, 255, cv::NORM_MINMAX);
  return t;
}

struct Rig {
  std::unique_ptr<Localizer> loc;
  Seen seen;
  cv::Mat texture = Texture();
  size_t imu_next = 0;
};

CameraCalibration Calibration() {
  CameraCalibration c;
  c.camera =
      Camera::Create(kW, kH, 250.0, 250.0, 159.5, 119.5, DistortionModel::kNone, Vec4::Zero())
          .value();
  return c;
}

/// A still device: the filter starts from the truth (identity) and sees the
/// same textured image at 20 Hz with the IMU at rest at 200 Hz.
void MakeRig(const LocalizerOptions& options, const Sim3d& T_map_world, Rig* rig) {
  const ImuNoise noise{1.7e-4, 2.0e-5, 2.0e-3, 3.0e-3, 200.0};
  Result<std::unique_ptr<Localizer>> loc = Localizer::Create(options, Calibration(), noise);
  ASSERT_TRUE(loc.ok()) << loc.status().ToString();
  rig->loc = std::move(*loc);
  ASSERT_TRUE(rig->loc->InitializeFromState(kT0, ImuState()).ok());
  ASSERT_TRUE(rig->loc
                  ->EnableMap(std::make_unique<FakeRenderer>(&rig->seen, rig->texture),
                              std::make_unique<FakeDescriptor>(&rig->seen), T_map_world)
                  .ok());
}

Result<LocalizerOutput> Step(Rig* rig, int k, bool rgb) {
  const int64_t t = kT0 + 50'000'000LL * k;
  for (; kT0 + 5'000'000LL * static_cast<int64_t>(rig->imu_next) <= t; ++rig->imu_next) {
    ImuSample s;
    s.t_ns = kT0 + 5'000'000LL * static_cast<int64_t>(rig->imu_next);
    s.accel = Vec3(0, 0, kGravity);
    NV_RETURN_IF_ERROR(rig->loc->AddImu(s));
  }
  cv::Mat img = rig->texture;
  if (rgb) cv::cvtColor(rig->texture, img, cv::COLOR_GRAY2RGB);
  return rig->loc->AddImage(t, img);
}

LocalizerOptions Options(int every_n, bool synchronous) {
  LocalizerOptions o;
  o.map.every_n_frames = every_n;
  o.map.synchronous = synchronous;
  o.map.worker.min_inliers = 8;
  o.map.worker.ransac_fallback = false;
  return o;
}

TEST(LocalizerTest, SynchronousJobsApplyToTheirOwnImageAndTheOutputComesAfter) {
  Rig rig;
  const Sim3d T_map_world(1.0, Quat::Identity(), Vec3(0.5, -0.25, 0.0));
  MakeRig(Options(3, true), T_map_world, &rig);
  ASSERT_NE(rig.loc, nullptr);
  int jobs = 0;
  for (int k = 0; k < 12; ++k) {
    Result<LocalizerOutput> out = Step(&rig, k, /*rgb=*/k % 2 == 1);
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    const int64_t t = kT0 + 50'000'000LL * k;
    if (k % 3 == 0 && out->estimate.tracking == TrackingState::kTracking) {
      ASSERT_EQ(out->map_jobs.size(), 1u) << k;
      const MapJobReport& j = out->map_jobs[0];
      EXPECT_EQ(j.clone_t_ns, t) << "its own clone";
      EXPECT_TRUE(j.ok) << j.message;
      EXPECT_GE(j.inliers, 8);
      EXPECT_TRUE(j.applied) << j.message;
      EXPECT_EQ(j.update.bearings, j.inliers) << "every inlier became a bearing";
      // Fused: attached to KLT tracks or triangulated and used at once (an
      // EKF update that changes the covariance reported below).
      EXPECT_GT(j.update.immediate_used, 0);
      EXPECT_EQ(j.update.rejected, 0);
      EXPECT_GE(j.update_ms, 0.0);
      EXPECT_EQ(out->map_matches, j.inliers);
      ++jobs;
    } else {
      EXPECT_TRUE(out->map_jobs.empty()) << k;
    }
    // The output is the filter state after this image's map update.
    const State& s = rig.loc->estimator().state();
    EXPECT_EQ(out->estimate.T_world_imu.p(), s.imu.p_world_imu) << k;
    EXPECT_EQ(out->estimate.v_world_imu, s.imu.v_world_imu) << k;
    EXPECT_EQ(out->estimate.pose_covariance, Mat6(s.P().topLeftCorner<6, 6>())) << k;
  }
  EXPECT_GE(jobs, 3);
  const MapStats st = rig.loc->map_stats();
  EXPECT_EQ(st.submitted, jobs);
  EXPECT_EQ(st.applied, jobs);
  EXPECT_EQ(st.completed, jobs);
  EXPECT_EQ(st.dropped + st.failed + st.skipped + st.stale, 0);

  std::lock_guard<std::mutex> lock(rig.seen.mu);
  ASSERT_EQ(static_cast<int>(rig.seen.render_poses.size()), jobs);
  // Rendered beside the clone: T_map_world * T_world_cam(k) * [b, 0, 0];
  // the still filter stays at the truth, T_world_cam = T_imu_cam = I.
  for (const SE3d& T : rig.seen.render_poses) {
    EXPECT_LT((T.p() - Vec3(0.5 + 0.10, -0.25, 0.0)).norm(), 1e-3) << T.p().transpose();
  }
  // The live image reached the worker grey, converted once from RGB.
  ASSERT_EQ(static_cast<int>(rig.seen.live_types.size()), jobs);
  for (size_t i = 0; i < rig.seen.live_types.size(); ++i) {
    EXPECT_EQ(rig.seen.live_types[i], CV_8UC1);
    EXPECT_DOUBLE_EQ(rig.seen.live_sums[i], cv::sum(rig.texture)[0]);
  }
}

TEST(LocalizerTest, TheWorkerThreadsResultsArriveOnALaterImageAndFinishDrains) {
  Rig rig;
  MakeRig(Options(1, false), Sim3d::Identity(), &rig);
  ASSERT_NE(rig.loc, nullptr);
  int64_t reported = 0;
  for (int k = 0; k < 15; ++k) {
    Result<LocalizerOutput> out = Step(&rig, k, false);
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    const int64_t t = kT0 + 50'000'000LL * k;
    for (const MapJobReport& j : out->map_jobs) {
      EXPECT_LT(j.clone_t_ns, t) << "a job never comes back on the image that submitted it";
      ++reported;
    }
  }
  Result<std::vector<MapJobReport>> last = rig.loc->Finish();
  ASSERT_TRUE(last.ok());
  reported += static_cast<int64_t>(last->size());
  const MapStats st = rig.loc->map_stats();
  EXPECT_GT(st.submitted, 0);
  EXPECT_EQ(st.completed, reported);
  // Every job was taken (applied or stale), dropped (latest wins) or
  // evicted (counted as stale).
  EXPECT_LE(st.completed + st.dropped, st.submitted);
  EXPECT_GE(st.completed + st.dropped + st.stale, st.submitted);
  EXPECT_EQ(st.failed, 0);
  EXPECT_GT(st.applied, 0);
}

TEST(LocalizerTest, BadImagesAreRejectedOnceWithBothSizes) {
  Rig rig;
  MakeRig(Options(1, true), Sim3d::Identity(), &rig);
  ASSERT_NE(rig.loc, nullptr);
  ASSERT_TRUE(Step(&rig, 0, false).ok());
  cv::Mat wrong(kH + 2, kW, CV_8UC3, cv::Scalar(1, 2, 3));
  Result<LocalizerOutput> out = rig.loc->AddImage(kT0 + 50'000'000LL, wrong);
  EXPECT_EQ(out.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(out.status().message().find("320x242"), std::string::npos) << out.status().message();
  EXPECT_NE(out.status().message().find("320x240"), std::string::npos);
  out = rig.loc->AddImage(kT0 + 50'000'000LL, cv::Mat(kH, kW, CV_16UC1, cv::Scalar(0)));
  EXPECT_EQ(out.status().code(), StatusCode::kInvalidArgument);
  out = rig.loc->AddImage(kT0 + 50'000'000LL, cv::Mat());
  EXPECT_EQ(out.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Step(&rig, 1, true).ok()) << "the rejected images changed nothing";
}

TEST(LocalizerTest, TheMapPresetsLoad) {
  for (const char* name : {"ar_table_map", "ar_table_map_d455"}) {
    Result<LocalizerOptions> o =
        LoadLocalizerOptions(testkit::SourceDir() + "/config/estimator/" + name + ".yaml");
    ASSERT_TRUE(o.ok()) << name << ": " << o.status().ToString();
    EXPECT_TRUE(o->Validate().ok()) << name;
    EXPECT_EQ(o->map.every_n_frames, 3) << name;
    EXPECT_TRUE(o->map.update.move_onto_track) << name;
    EXPECT_EQ(o->estimator.state.calibrate_extrinsics, std::string(name) == "ar_table_map_d455")
        << name;
  }
}

TEST(LocalizerTest, TheRealisticWorldPresetIsArTablePlusCalibrationAndNoise) {
  Result<LocalizerOptions> d455 =
      LoadLocalizerOptions(testkit::SourceDir() + "/config/estimator/ar_table_d455.yaml");
  ASSERT_TRUE(d455.ok()) << d455.status().ToString();
  EXPECT_TRUE(d455->Validate().ok());
  EXPECT_TRUE(d455->estimator.state.calibrate_extrinsics);
  EXPECT_TRUE(d455->estimator.state.calibrate_time_offset);
  EXPECT_DOUBLE_EQ(d455->estimator.propagator.gyro_noise_multiplier, 1.5);
  EXPECT_DOUBLE_EQ(d455->estimator.propagator.accel_walk_multiplier, 3.0);
  EXPECT_EQ(d455->estimator.tracker.window_size, 9) << "the rest is ar_table's";
}

TEST(LocalizerTest, MapOptionsLoadFromTheFlatMapSection) {
  Result<LocalizerOptions> o = LoadLocalizerOptionsFromString(
      "map:\n  baseline_m: 0.2\n  every_n_frames: 2\n  descriptor: akaze\n"
      "  descriptor_config: {threshold: 0.001}\n  matcher: {ratio: 0.7}\n  min_inliers: 5\n"
      "  sigma_px: 2.5\n  mode: bearing_depth\n  track_association_px: 3\n  synchronous: true\n"
      "  move_onto_track: false\n  track_offset_rel_sigma: 0.2\n  live_sigma_px: 0.5\n"
      "  keypoint_scale_noise: false\n");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->map.worker.baseline_m, 0.2);
  EXPECT_EQ(o->map.every_n_frames, 2);
  EXPECT_EQ(o->map.descriptor, "akaze");
  EXPECT_NE(o->map.descriptor_config.find("threshold"), std::string::npos);
  EXPECT_EQ(o->map.worker.matcher.ratio, 0.7);
  EXPECT_EQ(o->map.worker.min_inliers, 5);
  EXPECT_EQ(o->map.update.sigma_px, 2.5);
  EXPECT_EQ(o->map.update.mode, MapUpdateMode::kBearingDepth);
  EXPECT_EQ(o->map.update.track_association_px, 3.0);
  EXPECT_TRUE(o->map.synchronous);
  EXPECT_FALSE(o->map.update.move_onto_track);
  EXPECT_EQ(o->map.update.track_offset_rel_sigma, 0.2);
  EXPECT_EQ(o->map.update.live_sigma_px, 0.5);
  EXPECT_FALSE(o->map.update.keypoint_scale_noise);
  for (const auto& [yaml, key] : std::vector<std::pair<std::string, std::string>>{
           {"map: {sigma_pxx: 1}", "map.sigma_pxx"},
           {"map: {render_scale: 2}", "map.render_scale"},
           {"map: {mode: depth}", "map.mode"},
           {"map: {every_n_frames: 0}", "map.every_n_frames"},
           {"map: {matcher: {ratio: 7}}", "map.matcher.ratio"},
           {"map: {live_sigma_px: -1}", "map.live_sigma_px"},
           {"map: {track_offset_rel_sigma: 2}", "map.track_offset_rel_sigma"}}) {
    Result<LocalizerOptions> bad = LoadLocalizerOptionsFromString(yaml);
    EXPECT_FALSE(bad.ok()) << yaml;
    EXPECT_NE(bad.status().message().find(key), std::string::npos) << bad.status().message();
  }
}

}  // namespace
}  // namespace nerfvins::estimator
