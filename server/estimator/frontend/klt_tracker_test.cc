#include "server/estimator/frontend/klt_tracker.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <set>
#include <sstream>

#include "server/estimator/frontend/synthetic_images.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

using frontend_testing::Apply;
using frontend_testing::MakeTexture;
using frontend_testing::SimilarityAbout;
using frontend_testing::WarpView;

constexpr int kW = 424;
constexpr int kH = 240;
constexpr int64_t kDt = 33'333'333;  // 30 Hz

Camera SynthCamera() {
  return Camera::Create(kW, kH, 215.0, 215.0, 211.5, 119.5, DistortionModel::kNone, Vec4::Zero())
      .value();
}

std::unique_ptr<KltTracker> MakeTracker(const KltTrackerOptions& options = {},
                                        const Camera& camera = SynthCamera()) {
  auto tracker = KltTracker::Create(camera, options);
  EXPECT_TRUE(tracker.ok()) << tracker.status().ToString();
  return std::move(tracker).value();
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::map<FeatureId, Vec2> ActiveMap(const Tracker& tracker) {
  std::map<FeatureId, Vec2> m;
  for (const ActiveFeature& f : tracker.ActiveFeatures()) m[f.id] = f.uv;
  return m;
}

Vec2 ToVec(const cv::Point2d& p) { return Vec2(p.x, p.y); }
cv::Point2d ToPt(const Vec2& v) { return cv::Point2d(v.x(), v.y()); }

// A sequence of views of one texture under known homographies H_k_0.
struct WarpSequence {
  std::vector<cv::Mat> frames;
  std::vector<cv::Matx33d> H;  // H[k] maps frame-0 pixels to frame-k pixels
};

WarpSequence MakeHomographySequence(int num_frames, uint64_t seed) {
  constexpr int kMargin = 80;
  const cv::Mat texture = MakeTexture(kW + 2 * kMargin, kH + 2 * kMargin, seed);
  WarpSequence seq;
  for (int k = 0; k < num_frames; ++k) {
    const cv::Matx33d S = SimilarityAbout(cv::Point2d(211.5, 119.5), k * 0.4 * M_PI / 180.0,
                                          std::pow(1.003, k), cv::Point2d(1.6 * k, -0.9 * k));
    const cv::Matx33d P(1, 0, 0, 0, 1, 0, 2e-5 * k, -1e-5 * k, 1);
    seq.H.push_back(S * P);
    seq.frames.push_back(
        WarpView(texture, seq.H.back(), cv::Point2d(kMargin, kMargin), cv::Size(kW, kH)));
  }
  return seq;
}

// ---------------------------------------------------------------- options --

TEST(KltTrackerOptions, DefaultsAreValid) {
  const KltTrackerOptions options;
  EXPECT_TRUE(options.Validate().ok()) << options.Validate().ToString();
  EXPECT_EQ(options.num_features, 200);
  EXPECT_EQ(options.fast_threshold, 20);
  EXPECT_EQ(options.histogram, "equalize");
}

TEST(KltTrackerOptions, ValidateNamesTheKeyAndValue) {
  struct Case {
    std::function<void(KltTrackerOptions*)> mutate;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {[](auto* o) { o->num_features = 0; }, "tracker.num_features must be in [1, 10000], got 0"},
      {[](auto* o) { o->num_features = -3; }, "tracker.num_features must be in [1, 10000], got -3"},
      {[](auto* o) { o->num_features = 1 << 30; }, "tracker.num_features must be in [1, 10000]"},
      {[](auto* o) { o->fast_threshold = 0; }, "tracker.fast_threshold must be in [1, 255], got 0"},
      {[](auto* o) { o->grid_cols = 0; }, "tracker.grid_cols must be in [1, 256], got 0"},
      {[](auto* o) { o->grid_rows = -1; }, "tracker.grid_rows must be in [1, 256], got -1"},
      // 65536 x 65536 cells overflowed the cell count to 0 and divided by it.
      {[](auto* o) { o->grid_cols = 65536; }, "tracker.grid_cols must be in [1, 256], got 65536"},
      {[](auto* o) { o->grid_rows = 65536; }, "tracker.grid_rows must be in [1, 256], got 65536"},
      {[](auto* o) { o->border_px = 1 << 30; }, "tracker.border_px must be in [0, 10000]"},
      {[](auto* o) { o->klt_max_iterations = 1 << 30; }, "tracker.klt_max_iterations"},
      {[](auto* o) { o->clahe_tiles = 1 << 20; }, "tracker.clahe_tiles"},
      {[](auto* o) { o->min_pixel_distance = 1e300; }, "tracker.min_pixel_distance"},
      {[](auto* o) { o->min_pixel_distance = -1; }, "tracker.min_pixel_distance"},
      {[](auto* o) { o->min_pixel_distance = NAN; }, "tracker.min_pixel_distance"},
      {[](auto* o) { o->pyramid_levels = 9; }, "tracker.pyramid_levels must be in [0, 8], got 9"},
      {[](auto* o) { o->window_size = 3; }, "tracker.window_size must be in [5, 63], got 3"},
      {[](auto* o) { o->klt_max_iterations = 0; }, "tracker.klt_max_iterations"},
      {[](auto* o) { o->klt_epsilon_px = 0; }, "tracker.klt_epsilon_px"},
      {[](auto* o) { o->klt_min_eigen_threshold = -1; }, "tracker.klt_min_eigen_threshold"},
      {[](auto* o) { o->histogram = "gamma"; },
       "tracker.histogram must be one of none | equalize | clahe, got 'gamma'"},
      {[](auto* o) { o->clahe_clip_limit = 0; }, "tracker.clahe_clip_limit"},
      {[](auto* o) { o->clahe_tiles = 0; }, "tracker.clahe_tiles"},
      {[](auto* o) { o->fb_threshold_px = NAN; }, "tracker.fb_threshold_px"},
      {[](auto* o) { o->border_px = -2; }, "tracker.border_px must be in [0, 10000], got -2"},
      {[](auto* o) { o->ransac_threshold_px = 0; }, "tracker.ransac_threshold_px"},
      {[](auto* o) { o->ransac_confidence = 1.0; },
       "tracker.ransac_confidence must be in (0, 1), got 1"},
      {[](auto* o) { o->ransac_max_iterations = 0; }, "tracker.ransac_max_iterations"},
      {[](auto* o) { o->ransac_min_features = 7; },
       "tracker.ransac_min_features must be in [8, 10000], got 7"},
  };
  for (const Case& c : cases) {
    KltTrackerOptions options;
    c.mutate(&options);
    const Status s = options.Validate();
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.expected;
    EXPECT_NE(s.message().find(c.expected), std::string::npos)
        << "got '" << s.message() << "', expected it to contain '" << c.expected << "'";
    // Create refuses the same options.
    EXPECT_FALSE(KltTracker::Create(SynthCamera(), options).ok()) << c.expected;
  }
}

TEST(KltTracker, CreateRejectsBadCameraAndBorder) {
  const auto no_camera = KltTracker::Create(Camera(), KltTrackerOptions());
  ASSERT_FALSE(no_camera.ok());
  EXPECT_NE(no_camera.status().message().find("0x0"), std::string::npos)
      << no_camera.status().message();
  KltTrackerOptions options;
  options.border_px = 60;  // >= 240 / 4
  const auto wide_border = KltTracker::Create(SynthCamera(), options);
  ASSERT_FALSE(wide_border.ok());
  EXPECT_NE(wide_border.status().message().find("tracker.border_px"), std::string::npos)
      << wide_border.status().message();
}

TEST(KltTracker, CreateRejectsGridCellsSmallerThanEightPixels) {
  KltTrackerOptions options;
  options.grid_cols = kW / 8 + 1;
  const auto too_many_cols = KltTracker::Create(SynthCamera(), options);
  ASSERT_FALSE(too_many_cols.ok());
  EXPECT_NE(too_many_cols.status().message().find("tracker.grid_cols must be <= width / 8"),
            std::string::npos)
      << too_many_cols.status().message();
  options = KltTrackerOptions();
  options.grid_rows = kH / 8 + 1;
  const auto too_many_rows = KltTracker::Create(SynthCamera(), options);
  ASSERT_FALSE(too_many_rows.ok());
  EXPECT_NE(too_many_rows.status().message().find("tracker.grid_rows must be <= height / 8"),
            std::string::npos)
      << too_many_rows.status().message();
  // The largest allowed grid tracks.
  options = KltTrackerOptions();
  options.grid_cols = kW / 8;
  options.grid_rows = kH / 8;
  auto tracker = KltTracker::Create(SynthCamera(), options);
  ASSERT_TRUE(tracker.ok()) << tracker.status().ToString();
  const cv::Mat texture = MakeTexture(kW, kH, 5);
  ASSERT_TRUE((*tracker)->Track(100, texture).ok());
  EXPECT_GT((*tracker)->ActiveFeatures().size(), 0u);
}

// -------------------------------------------------------------- bad input --

TEST(KltTracker, RejectsBadImagesWithoutChangingState) {
  auto tracker = MakeTracker();
  const cv::Mat texture = MakeTexture(kW, kH, 5);

  auto empty = tracker->Track(100, cv::Mat());
  ASSERT_FALSE(empty.ok());
  EXPECT_EQ(empty.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(empty.status().message().find("empty"), std::string::npos);

  auto wrong_size = tracker->Track(100, cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)));
  ASSERT_FALSE(wrong_size.ok());
  EXPECT_NE(wrong_size.status().message().find("640x480"), std::string::npos)
      << wrong_size.status().message();
  EXPECT_NE(wrong_size.status().message().find("424x240"), std::string::npos)
      << wrong_size.status().message();

  for (int type : {CV_32FC1, CV_8UC4, CV_16UC1, CV_8UC2}) {
    auto wrong_type = tracker->Track(100, cv::Mat(kH, kW, type, cv::Scalar(0)));
    ASSERT_FALSE(wrong_type.ok());
    EXPECT_EQ(wrong_type.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(wrong_type.status().message().find(cv::typeToString(type)), std::string::npos)
        << wrong_type.status().message();
  }
  EXPECT_FALSE(tracker->last_t_ns().has_value());
  EXPECT_EQ(tracker->database()->size(), 0u);

  auto first = tracker->Track(100, texture);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const auto active = ActiveMap(*tracker);
  EXPECT_EQ(active.size(), 200u);

  for (int64_t bad_t : {int64_t{100}, int64_t{50}}) {
    auto stale = tracker->Track(bad_t, texture);
    ASSERT_FALSE(stale.ok());
    EXPECT_EQ(stale.status().code(), StatusCode::kInvalidArgument);
    const std::string& msg = stale.status().message();
    EXPECT_NE(msg.find("t_ns=" + std::to_string(bad_t) + " after t_ns=100"), std::string::npos)
        << msg;
  }
  EXPECT_EQ(ActiveMap(*tracker), active);
  EXPECT_EQ(*tracker->last_t_ns(), 100);

  auto next = tracker->Track(200, texture);
  ASSERT_TRUE(next.ok()) << next.status().ToString();
  EXPECT_EQ(next->num_tracked, 200);  // same image: everything tracks
  EXPECT_EQ(next->num_new, 0);
}

TEST(KltTracker, RgbInputMatchesGrey) {
  const WarpSequence seq = MakeHomographySequence(4, 21);
  auto grey_tracker = MakeTracker();
  auto rgb_tracker = MakeTracker();
  for (size_t k = 0; k < seq.frames.size(); ++k) {
    cv::Mat rgb;
    cv::cvtColor(seq.frames[k], rgb, cv::COLOR_GRAY2RGB);
    ASSERT_TRUE(grey_tracker->Track(k * kDt, seq.frames[k]).ok());
    ASSERT_TRUE(rgb_tracker->Track(k * kDt, rgb).ok());
    EXPECT_EQ(ActiveMap(*grey_tracker), ActiveMap(*rgb_tracker)) << "frame " << k;
  }
}

// -------------------------------------------------------------- detection --

TEST(KltTracker, DetectsWellSpreadFeatures) {
  const KltTrackerOptions options;
  auto tracker = MakeTracker(options);
  auto stats = tracker->Track(0, MakeTexture(kW, kH, 11));
  ASSERT_TRUE(stats.ok()) << stats.status().ToString();
  EXPECT_EQ(stats->num_new, options.num_features);
  EXPECT_EQ(stats->num_active, options.num_features);
  EXPECT_EQ(stats->num_tracked, 0);

  const auto features = tracker->ActiveFeatures();
  ASSERT_EQ(features.size(), static_cast<size_t>(options.num_features));
  const int cells = options.grid_cols * options.grid_rows;
  const int quota = (options.num_features + cells - 1) / cells;
  std::vector<int> per_cell(cells, 0);
  for (size_t i = 0; i < features.size(); ++i) {
    EXPECT_EQ(features[i].id, i + 1);  // fresh ids from 1
    const Vec2& uv = features[i].uv;
    EXPECT_TRUE(SynthCamera().InImage(uv, options.border_px)) << uv.transpose();
    const int cx = static_cast<int>(uv.x() / (static_cast<double>(kW) / options.grid_cols));
    const int cy = static_cast<int>(uv.y() / (static_cast<double>(kH) / options.grid_rows));
    ++per_cell[cy * options.grid_cols + cx];
    for (size_t j = 0; j < i; ++j) {
      EXPECT_GE((features[j].uv - uv).norm(), options.min_pixel_distance)
          << "features " << features[j].id << " and " << features[i].id;
    }
  }
  // The texture is rich everywhere: (almost) every cell is filled to its
  // quota; the few corners a corner cell lacks are made up elsewhere.
  int at_quota = 0;
  for (int c = 0; c < cells; ++c) {
    EXPECT_GE(per_cell[c], quota - 2) << "cell " << c;
    at_quota += per_cell[c] == quota;
  }
  EXPECT_GE(at_quota, cells * 9 / 10);

  // Every feature has one observation at t = 0 with the undistorted coordinate.
  const auto db = tracker->database();
  EXPECT_EQ(db->size(), features.size());
  for (const ActiveFeature& f : features) {
    const auto track = db->Get(f.id);
    ASSERT_TRUE(track.has_value());
    ASSERT_EQ(track->observations.size(), 1u);
    EXPECT_EQ(track->observations[0].t_ns, 0);
    EXPECT_EQ(track->observations[0].uv, f.uv);
    Vec2 xy;
    ASSERT_TRUE(SynthCamera().UndistortToNormalized(f.uv, &xy));
    EXPECT_MATRIX_NEAR(track->observations[0].xy, xy, 1e-12);
  }
}

TEST(KltTracker, FillsUpFromTexturedCellsWhenOthersAreBlank) {
  cv::Mat image = MakeTexture(kW, kH, 12);
  image(cv::Rect(0, 0, kW / 2, kH)).setTo(cv::Scalar(128));  // left half blank
  KltTrackerOptions options;
  options.num_features = 120;  // quota 3 per cell: the 20 textured cells hold 60
  auto tracker = MakeTracker(options);
  auto stats = tracker->Track(0, image);
  ASSERT_TRUE(stats.ok());
  // Only the right-hand cells have corners; they take more than their quota
  // so the target is still reached, with the spacing kept.
  EXPECT_EQ(stats->num_new, options.num_features);
  const auto features = tracker->ActiveFeatures();
  for (size_t i = 0; i < features.size(); ++i) {
    EXPECT_GE(features[i].uv.x(), kW / 2 - 3.0);
    for (size_t j = 0; j < i; ++j) {
      EXPECT_GE((features[j].uv - features[i].uv).norm(), options.min_pixel_distance);
    }
  }
}

// --------------------------------------------------------------- tracking --

class KltTrackerWindowTest : public ::testing::TestWithParam<int> {};

TEST_P(KltTrackerWindowTest, TracksHomographyWithSubpixelAccuracyAndStableIds) {
  KltTrackerOptions options;
  options.window_size = GetParam();
  auto tracker = MakeTracker(options);
  const WarpSequence seq = MakeHomographySequence(12, 7);
  const Camera camera = SynthCamera();

  std::map<FeatureId, std::pair<int, Vec2>> first_seen;  // id -> (frame, uv)
  std::set<FeatureId> frame0_ids;
  FeatureId max_id = 0;
  std::vector<double> errors;
  int rejected_ransac = 0;
  int rejected_klt = 0;
  int tracked = 0;
  for (size_t k = 0; k < seq.frames.size(); ++k) {
    const int64_t t_ns = 1000 + static_cast<int64_t>(k) * kDt;
    auto stats = tracker->Track(t_ns, seq.frames[k]);
    ASSERT_TRUE(stats.ok()) << stats.status().ToString();
    EXPECT_EQ(stats->num_active, options.num_features) << "frame " << k;
    EXPECT_EQ(stats->num_active, stats->num_tracked + stats->num_new);
    rejected_ransac += stats->num_rejected_ransac;
    rejected_klt += stats->num_rejected_klt;
    tracked += stats->num_tracked;
    const FeatureId max_before = max_id;
    for (const ActiveFeature& f : tracker->ActiveFeatures()) {
      auto it = first_seen.find(f.id);
      if (it == first_seen.end()) {
        // A new id is larger than every id handed out before: never reused.
        EXPECT_GT(f.id, max_before);
        first_seen[f.id] = {static_cast<int>(k), f.uv};
        if (k == 0) frame0_ids.insert(f.id);
      } else {
        const auto& [j, uv_j] = it->second;
        const cv::Matx33d H_k_j = seq.H[k] * seq.H[j].inv();
        errors.push_back((f.uv - ToVec(Apply(H_k_j, ToPt(uv_j)))).norm());
      }
      max_id = std::max(max_id, f.id);
      // The database holds one observation per image since the track began.
      const auto track = tracker->database()->Get(f.id);
      ASSERT_TRUE(track.has_value());
      EXPECT_EQ(track->observations.size(), k - first_seen[f.id].first + 1);
      EXPECT_EQ(track->observations.back().t_ns, t_ns);
      EXPECT_EQ(track->observations.back().uv, f.uv);
    }
  }
  ASSERT_GT(errors.size(), 1000u);
  const double median = Median(errors);
  std::sort(errors.begin(), errors.end());
  const double p95 = errors[errors.size() * 95 / 100];
  std::cout << "window " << GetParam() << ": " << errors.size()
            << " tracked positions, median error " << median << " px, p95 " << p95 << " px; "
            << rejected_klt << " tracks lost to KLT, " << rejected_ransac << " to RANSAC\n";
  EXPECT_LT(median, 0.1);
  // Every track here is an inlier: RANSAC keeps (almost) all of them.
  EXPECT_LT(rejected_ransac, 0.01 * tracked);

  // Frame-0 features whose true position stays well inside the image survive.
  int expected = 0;
  int survived = 0;
  const auto active = ActiveMap(*tracker);
  for (FeatureId id : frame0_ids) {
    const Vec2 truth = ToVec(Apply(seq.H.back(), ToPt(first_seen[id].second)));
    if (!camera.InImage(truth, options.border_px + 2.0)) continue;
    ++expected;
    survived += active.count(id);
  }
  EXPECT_GT(expected, 150);
  EXPECT_GE(survived, 0.9 * expected) << survived << " of " << expected;
}

INSTANTIATE_TEST_SUITE_P(Windows, KltTrackerWindowTest, ::testing::Values(15, 21));

TEST(KltTracker, HistogramModesTrack) {
  const WarpSequence seq = MakeHomographySequence(4, 8);
  for (const std::string mode : {"none", "clahe"}) {
    KltTrackerOptions options;
    options.histogram = mode;
    auto tracker = MakeTracker(options);
    std::map<FeatureId, Vec2> first;
    std::vector<double> errors;
    for (size_t k = 0; k < seq.frames.size(); ++k) {
      ASSERT_TRUE(tracker->Track(static_cast<int64_t>(k) * kDt, seq.frames[k]).ok());
      for (const ActiveFeature& f : tracker->ActiveFeatures()) {
        if (k == 0) first[f.id] = f.uv;
        if (k == 0 || !first.count(f.id)) continue;
        errors.push_back((f.uv - ToVec(Apply(seq.H[k], ToPt(first[f.id])))).norm());
      }
    }
    EXPECT_GT(errors.size(), 400u) << mode;
    EXPECT_LT(Median(errors), 0.1) << mode;
  }
}

TEST(KltTracker, IsDeterministic) {
  const WarpSequence seq = MakeHomographySequence(6, 9);
  auto a = MakeTracker();
  auto b = MakeTracker();
  for (size_t k = 0; k < seq.frames.size(); ++k) {
    const auto sa = a->Track(static_cast<int64_t>(k) * kDt, seq.frames[k]);
    const auto sb = b->Track(static_cast<int64_t>(k) * kDt, seq.frames[k]);
    ASSERT_TRUE(sa.ok() && sb.ok());
    EXPECT_EQ(sa->num_new, sb->num_new);
    EXPECT_EQ(sa->num_rejected_ransac, sb->num_rejected_ransac);
    EXPECT_EQ(ActiveMap(*a), ActiveMap(*b)) << "frame " << k;  // bitwise equal pixels
  }
}

// Pure camera rotation of 3 deg per frame (~21 px of image motion) with a
// single pyramid level: beyond what KLT can find from the previous pixel, but
// exact with the rotation-only prediction.
TEST(KltTracker, RotationPredictionTracksLargeMotion) {
  // A narrower lens than SynthCamera (56 deg), so that the rotation moves the
  // image a lot while deforming it little (KLT models translation only).
  const Camera camera =
      Camera::Create(kW, kH, 400.0, 400.0, 211.5, 119.5, DistortionModel::kNone, Vec4::Zero())
          .value();
  const cv::Matx33d K(camera.fx(), 0, camera.cx(), 0, camera.fy(), camera.cy(), 0, 0, 1);
  const double step = 3.0 * M_PI / 180.0;
  const Mat3 R_step = Eigen::AngleAxisd(step, Vec3(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  constexpr int kMargin = 160;
  const cv::Mat texture = MakeTexture(kW + 2 * kMargin, kH + 2 * kMargin, 13);
  std::vector<cv::Mat> frames;
  std::vector<cv::Matx33d> H;
  Mat3 R_k_0 = Mat3::Identity();
  for (int k = 0; k < 4; ++k) {
    cv::Matx33d R;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = R_k_0(r, c);
    }
    H.push_back(K * R * K.inv());  // x_k ~ K R_k_0 K^-1 x_0
    frames.push_back(WarpView(texture, H.back(), cv::Point2d(kMargin, kMargin), cv::Size(kW, kH)));
    R_k_0 = R_step * R_k_0;
  }

  auto run = [&](bool predict, std::vector<double>* errors) {
    KltTrackerOptions options;
    options.pyramid_levels = 0;
    auto tracker = MakeTracker(options, camera);
    std::map<FeatureId, Vec2> first;
    int good = 0;
    for (size_t k = 0; k < frames.size(); ++k) {
      if (predict && k > 0) tracker->SetPredictedRotation(R_step);
      EXPECT_TRUE(tracker->Track(static_cast<int64_t>(k + 1) * kDt, frames[k]).ok());
      for (const ActiveFeature& f : tracker->ActiveFeatures()) {
        if (k == 0) first[f.id] = f.uv;
        if (k == 0 || !first.count(f.id)) continue;
        const double e = (f.uv - ToVec(Apply(H[k], ToPt(first[f.id])))).norm();
        errors->push_back(e);
        if (k == frames.size() - 1 && e < 0.5) ++good;
      }
    }
    return good;
  };
  std::vector<double> errors_predicted;
  std::vector<double> errors_plain;
  const int good_predicted = run(true, &errors_predicted);
  const int good_plain = run(false, &errors_plain);
  std::cout << "after 3 rotations: " << good_predicted << " tracks correct with prediction, "
            << good_plain << " without\n";
  EXPECT_GT(good_predicted, 100);  // 9 deg of rotation moves some out of view
  EXPECT_LT(Median(errors_predicted), 0.1);
  EXPECT_LT(good_plain, good_predicted / 3);
}

// Background: a camera translating along x past eight vertical strips at
// different depths, so each strip slides horizontally at its own speed (1 to
// 6 px/frame). That parallax pins the epipolar geometry (epipole at infinity
// along x). A patch moves (2, 3) px/frame on top: an independently moving
// object, trackable by KLT but off its epipolar line by 3 px. RANSAC must drop
// it; with RANSAC disabled its tracks survive.
//
// (With little parallax, e.g. two layers at 1 and 2 px/frame, a wrong F
// explains the patch as well within 1 px: the F-test between consecutive
// frames only rejects what the background geometry constrains.)
TEST(KltTracker, RansacRejectsAnIndependentlyMovingPatch) {
  constexpr int kMargin = 60;
  const cv::Mat background = MakeTexture(kW + 2 * kMargin, kH + 2 * kMargin, 31);
  const cv::Mat patch = MakeTexture(kW + 2 * kMargin, kH + 2 * kMargin, 33);
  const double strip_dx[8] = {1.0, 3.0, 5.0, 2.0, 6.0, 4.0, 1.5, 3.5};
  const int strip_w = kW / 8;
  const cv::Rect patch_roi(50, 50, 150, 120);
  auto translation = [](double dx, double dy) { return cv::Matx33d(1, 0, dx, 0, 1, dy, 0, 0, 1); };
  const cv::Point2d offset(kMargin, kMargin);
  const cv::Size size(kW, kH);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 8; ++k) {
    cv::Mat frame(size, CV_8UC1);
    for (int s = 0; s < 8; ++s) {
      const cv::Rect roi(s * strip_w, 0, s == 7 ? kW - 7 * strip_w : strip_w, kH);
      WarpView(background, translation(strip_dx[s] * k, 0.0), offset, size)(roi).copyTo(frame(roi));
    }
    WarpView(patch, translation(2.0 * k, 3.0 * k), offset, size)(patch_roi).copyTo(
        frame(patch_roi));
    frames.push_back(frame);
  }

  auto run = [&](bool ransac, int* in_patch_at_start, int* rejected_ransac) {
    KltTrackerOptions options;
    // Never enough tracks (at most num_features = 200 here; 10000 is the bound): off.
    if (!ransac) options.ransac_min_features = 10000;
    auto tracker = MakeTracker(options);
    int violations = 0;
    *rejected_ransac = 0;
    std::map<FeatureId, Vec2> previous;
    for (size_t k = 0; k < frames.size(); ++k) {
      auto stats = tracker->Track(static_cast<int64_t>(k + 1) * kDt, frames[k]);
      EXPECT_TRUE(stats.ok());
      *rejected_ransac += stats->num_rejected_ransac;
      const auto active = ActiveMap(*tracker);
      if (k == 0) {
        *in_patch_at_start = 0;
        const cv::Rect inner(patch_roi.x + 10, patch_roi.y + 10, patch_roi.width - 20,
                             patch_roi.height - 20);
        for (const auto& [id, uv] : active) {
          *in_patch_at_start += inner.contains(cv::Point(uv.x(), uv.y()));
        }
      }
      for (const auto& [id, uv] : active) {
        auto it = previous.find(id);
        // Every surviving track moved (almost) horizontally, like the background.
        if (it != previous.end() && std::abs(uv.y() - it->second.y()) > 1.5) ++violations;
      }
      previous = active;
    }
    return violations;
  };
  int in_patch = 0;
  int rejected = 0;
  const int violations_with_ransac = run(true, &in_patch, &rejected);
  EXPECT_GE(in_patch, 15);  // the patch holds features, so the test can fail
  EXPECT_EQ(violations_with_ransac, 0);
  EXPECT_GE(rejected, in_patch);
  int rejected_off = 0;
  const int violations_without_ransac = run(false, &in_patch, &rejected_off);
  EXPECT_EQ(rejected_off, 0);
  EXPECT_GE(violations_without_ransac, in_patch);  // KLT alone follows the patch
  std::cout << in_patch << " features in the patch; RANSAC rejected " << rejected
            << " tracks; without RANSAC " << violations_without_ransac
            << " outlier steps survive\n";
}

// ------------------------------------------------------------- AddFeature --

TEST(KltTracker, AddFeatureSeedsATrack) {
  auto tracker = MakeTracker();
  const auto before = tracker->AddFeature(Vec2(100, 100));
  ASSERT_FALSE(before.ok());
  EXPECT_EQ(before.status().code(), StatusCode::kFailedPrecondition);

  const WarpSequence seq = MakeHomographySequence(2, 41);
  ASSERT_TRUE(tracker->Track(5000, seq.frames[0]).ok());
  for (const Vec2& bad : {Vec2(-3, 50), Vec2(100, kH + 1.0), Vec2(2, 50), Vec2(NAN, 20)}) {
    const auto r = tracker->AddFeature(bad);
    ASSERT_FALSE(r.ok()) << bad.transpose();
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("424x240"), std::string::npos) << r.status().message();
  }

  // Seed a track a little off the strongest corner (textured neighbourhood).
  const ActiveFeature strongest = tracker->ActiveFeatures().front();
  const Vec2 seed = strongest.uv + Vec2(0.3, -0.2);
  const auto id = tracker->AddFeature(seed);
  ASSERT_TRUE(id.ok()) << id.status().ToString();
  EXPECT_EQ(*id, 201u);  // fresh: after the 200 detected ones
  const auto track = tracker->database()->Get(*id);
  ASSERT_TRUE(track.has_value());
  ASSERT_EQ(track->observations.size(), 1u);
  EXPECT_EQ(track->observations[0].t_ns, 5000);
  EXPECT_MATRIX_NEAR(track->observations[0].uv, seed, 1e-4);
  EXPECT_MATRIX_NEAR(track->observations[0].xy,
                     Vec2((seed.x() - 211.5) / 215.0, (seed.y() - 119.5) / 215.0), 1e-6);
  EXPECT_EQ(ActiveMap(*tracker).count(*id), 1u);

  auto stats = tracker->Track(6000, seq.frames[1]);
  ASSERT_TRUE(stats.ok());
  EXPECT_GE(stats->num_active, 200);  // refilled to the target, the seed included
  const auto active = ActiveMap(*tracker);
  ASSERT_EQ(active.count(*id), 1u);
  EXPECT_LT((active.at(*id) - ToVec(Apply(seq.H[1], ToPt(seed)))).norm(), 0.1);
  EXPECT_EQ(tracker->database()->Get(*id)->observations.size(), 2u);
}

TEST(KltTracker, ResetStartsOverWithFreshIds) {
  auto tracker = MakeTracker();
  const cv::Mat image = MakeTexture(kW, kH, 3);
  ASSERT_TRUE(tracker->Track(1, image).ok());
  tracker->Reset();
  EXPECT_TRUE(tracker->ActiveFeatures().empty());
  auto stats = tracker->Track(2, image);
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->num_tracked, 0);
  EXPECT_EQ(stats->num_new, 200);
  EXPECT_EQ(tracker->ActiveFeatures().front().id, 201u);
  EXPECT_EQ(tracker->database()->size(), 400u);  // the database is the caller's to prune
}

// --------------------------------------------------------------- real data --

// The MAV stands on the ground for the whole excerpt, but with its rotors
// running it rocks by up to ~0.2 deg: tracking every image straight from
// image 0 (no accumulation) shows the content shifting by up to ~1.6 px
// (about 1 px around image 15, 1.2 to 1.6 px after image 75), and the gyro
// standard deviation is 0.04 rad/s against 0.0024 rad/s of sensor noise. So
// "still" holds only for the first ~0.4 s; afterwards the test compares the
// chained tracks against that direct image-0 -> image-k reference.
TEST(KltTracker, EurocNearlyStaticCameraKeepsTracks) {
  NV_REQUIRE_SHARED(cam_dir, "data/euroc_v1_01_start/mav0/cam0");
  std::ifstream csv(cam_dir + "/data.csv");
  ASSERT_TRUE(csv.good()) << cam_dir << "/data.csv";
  std::vector<std::pair<int64_t, std::string>> records;
  std::string line;
  while (std::getline(csv, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t comma = line.find(',');
    ASSERT_NE(comma, std::string::npos) << line;
    std::string name = line.substr(comma + 1);
    while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
    records.emplace_back(std::stoll(line.substr(0, comma)), cam_dir + "/data/" + name);
  }
  ASSERT_EQ(records.size(), 95u);

  // cam0 of ../shared/data/calib/euroc/kalibr_imucam_chain.yaml.
  const auto camera =
      Camera::Create(752, 480, 458.654, 457.296, 367.215, 248.375, DistortionModel::kRadtan,
                     Vec4(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05));
  ASSERT_TRUE(camera.ok()) << camera.status().ToString();
  const KltTrackerOptions options;
  auto tracker = MakeTracker(options, *camera);

  std::vector<FeatureId> ids0;
  std::vector<cv::Point2f> uv0;
  cv::Mat grey0;
  std::vector<double> drift_all;
  for (size_t k = 0; k < records.size(); ++k) {
    const cv::Mat image = cv::imread(records[k].second, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(image.empty()) << records[k].second;
    ASSERT_EQ(image.type(), CV_8UC1);
    auto stats = tracker->Track(records[k].first, image);
    ASSERT_TRUE(stats.ok()) << stats.status().ToString();
    const auto active = ActiveMap(*tracker);
    cv::Mat grey;
    cv::equalizeHist(image, grey);  // the tracker's photometric normalization
    if (k == 0) {
      EXPECT_EQ(active.size(), 200u);
      for (const auto& [id, uv] : active) {
        ids0.push_back(id);
        uv0.emplace_back(uv.x(), uv.y());
      }
      grey0 = grey;
      continue;
    }
    // Reference: the image-0 features tracked straight into image k.
    std::vector<cv::Point2f> direct;
    std::vector<unsigned char> status;
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(grey0, grey, uv0, direct, status, err,
                             cv::Size(options.window_size, options.window_size),
                             options.pyramid_levels);
    std::vector<double> motion;
    std::vector<double> drift;
    for (size_t i = 0; i < ids0.size(); ++i) {
      const auto it = active.find(ids0[i]);
      if (it == active.end()) continue;
      motion.push_back((it->second - Vec2(uv0[i].x, uv0[i].y)).norm());
      if (status[i]) drift.push_back((it->second - Vec2(direct[i].x, direct[i].y)).norm());
    }
    drift_all.insert(drift_all.end(), drift.begin(), drift.end());
    if (k == 8 || k == 20 || k == records.size() - 1) {
      std::cout << "image " << k << ": " << motion.size() << " of " << ids0.size()
                << " image-0 features tracked, median motion " << Median(motion)
                << " px, median difference to direct tracking " << Median(drift) << " px\n";
    }
    if (k <= 8) {
      EXPECT_LT(Median(motion), 0.5) << "image " << k;  // truly still
    }
    if (k == 20) {
      EXPECT_GT(motion.size(), 0.8 * ids0.size());
    }
    ASSERT_GT(drift.size(), ids0.size() / 2) << "image " << k;
    EXPECT_LT(Median(drift), 0.1) << "image " << k;
  }
  std::sort(drift_all.begin(), drift_all.end());
  std::cout << "chained vs direct over all images: median " << Median(drift_all) << " px, p95 "
            << drift_all[drift_all.size() * 95 / 100] << " px\n";

  // Observations carry a consistent undistorted coordinate.
  for (const auto& [id, uv] : ActiveMap(*tracker)) {
    const auto track = tracker->database()->Get(id);
    ASSERT_TRUE(track.has_value());
    const FeatureObservation& obs = track->observations.back();
    EXPECT_MATRIX_NEAR(camera->DistortNormalized(obs.xy), obs.uv, 1e-6);
  }
}

}  // namespace
}  // namespace nerfvins
