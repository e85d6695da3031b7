#include "server/estimator/map/matcher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <random>
#include <set>

#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

cv::Mat RandomBinary(int rows, int cols, std::mt19937& rng) {
  cv::Mat m(rows, cols, CV_8U);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) m.at<uint8_t>(i, j) = static_cast<uint8_t>(byte(rng));
  return m;
}

cv::Mat RandomUnitFloat(int rows, int cols, std::mt19937& rng) {
  cv::Mat m(rows, cols, CV_32F);
  std::normal_distribution<float> g(0.0f, 1.0f);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) m.at<float>(i, j) = g(rng);
    cv::normalize(m.row(i), m.row(i));
  }
  return m;
}

/// Flips `bits` distinct random bits of a binary row.
void FlipBits(cv::Mat row, int bits, std::mt19937& rng) {
  std::set<int> flipped;
  std::uniform_int_distribution<int> pick(0, row.cols * 8 - 1);
  while (static_cast<int>(flipped.size()) < bits) flipped.insert(pick(rng));
  for (int b : flipped) row.at<uint8_t>(0, b / 8) ^= static_cast<uint8_t>(1u << (b % 8));
}

/// Reference nearest neighbours by cv::norm (best, d1, d2).
struct Nn {
  int best;
  double d1, d2;
};
Nn ReferenceNn(const cv::Mat& q, const cv::Mat& train, int norm) {
  Nn r{-1, 1e300, 1e300};
  for (int j = 0; j < train.rows; ++j) {
    const double d = cv::norm(q, train.row(j), norm);
    if (d < r.d1) {
      r.d2 = r.d1;
      r.d1 = d;
      r.best = j;
    } else if (d < r.d2) {
      r.d2 = d;
    }
  }
  return r;
}

// A query set made of a permuted, perturbed subset of the train set (the
// true correspondences) plus unrelated descriptors (no correspondence).
struct MatchProblem {
  cv::Mat query, train;
  std::vector<int> truth;  // truth[q] = train row or -1
};

MatchProblem BinaryProblem(int n_train, int n_true, int n_outliers, int bytes, int flips,
                           uint32_t seed) {
  std::mt19937 rng(seed);
  MatchProblem p;
  p.train = RandomBinary(n_train, bytes, rng);
  std::vector<int> rows(n_train);
  for (int i = 0; i < n_train; ++i) rows[i] = i;
  std::shuffle(rows.begin(), rows.end(), rng);
  p.query = cv::Mat(n_true + n_outliers, bytes, CV_8U);
  p.truth.assign(n_true + n_outliers, -1);
  for (int i = 0; i < n_true; ++i) {
    p.train.row(rows[i]).copyTo(p.query.row(i));
    FlipBits(p.query.row(i), flips, rng);
    p.truth[i] = rows[i];
  }
  RandomBinary(n_outliers, bytes, rng).copyTo(p.query.rowRange(n_true, n_true + n_outliers));
  return p;
}

MatchProblem FloatProblem(int n_train, int n_true, int n_outliers, int dim, float noise,
                          uint32_t seed) {
  std::mt19937 rng(seed);
  MatchProblem p;
  p.train = RandomUnitFloat(n_train, dim, rng);
  std::vector<int> rows(n_train);
  for (int i = 0; i < n_train; ++i) rows[i] = i;
  std::shuffle(rows.begin(), rows.end(), rng);
  p.query = cv::Mat(n_true + n_outliers, dim, CV_32F);
  p.truth.assign(n_true + n_outliers, -1);
  std::normal_distribution<float> g(0.0f, noise);
  for (int i = 0; i < n_true; ++i) {
    for (int j = 0; j < dim; ++j) p.query.at<float>(i, j) = p.train.at<float>(rows[i], j) + g(rng);
    cv::normalize(p.query.row(i), p.query.row(i));
    p.truth[i] = rows[i];
  }
  RandomUnitFloat(n_outliers, dim, rng).copyTo(p.query.rowRange(n_true, n_true + n_outliers));
  return p;
}

void ExpectExactlyTheTruth(const std::vector<DescriptorMatch>& matches, const MatchProblem& p) {
  std::vector<int> got(p.truth.size(), -1);
  for (const auto& m : matches) {
    ASSERT_GE(m.query, 0);
    ASSERT_LT(m.query, static_cast<int>(p.truth.size()));
    got[m.query] = m.train;
  }
  int wrong = 0, missed = 0;
  for (size_t q = 0; q < p.truth.size(); ++q) {
    if (p.truth[q] >= 0 && got[q] != p.truth[q]) ++missed;
    if (p.truth[q] < 0 && got[q] >= 0) ++wrong;
  }
  EXPECT_EQ(missed, 0) << "true correspondences not returned";
  EXPECT_EQ(wrong, 0) << "outlier queries matched";
}

TEST(MatcherOptions, Validate) {
  MatcherOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.ratio = 1.5;
  Status s = o.Validate("map.matcher");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("map.matcher.ratio"), std::string::npos) << s.message();
  o = MatcherOptions{};
  o.ratio = 0.0;
  EXPECT_FALSE(o.Validate().ok());
  o = MatcherOptions{};
  o.max_distance = -1;
  EXPECT_NE(o.Validate().message().find("matcher.max_distance"), std::string::npos);
  o = MatcherOptions{};
  o.threads = -2;
  EXPECT_NE(o.Validate().message().find("matcher.threads"), std::string::npos);

  EpipolarCheckOptions e;
  EXPECT_TRUE(e.Validate().ok());
  e.max_error_px = 0;
  EXPECT_NE(e.Validate().message().find("epipolar.max_error_px"), std::string::npos);
  FundamentalRansacOptions r;
  EXPECT_TRUE(r.Validate().ok());
  r.confidence = 1.0;
  EXPECT_NE(r.Validate().message().find("ransac.confidence"), std::string::npos);
  r = FundamentalRansacOptions{};
  r.min_matches = 7;
  EXPECT_FALSE(r.Validate().ok());
}

TEST(MatchDescriptors, HammingFindsTrueCorrespondencesAndRejectsOutliers) {
  const MatchProblem p = BinaryProblem(500, 300, 200, 32, 12, 7);
  MatchStats stats;
  auto m = MatchDescriptors(p.query, p.train, cv::NORM_HAMMING, {}, &stats);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ExpectExactlyTheTruth(*m, p);
  EXPECT_EQ(stats.num_query, 500);
  EXPECT_EQ(stats.num_train, 500);
  EXPECT_EQ(stats.matches, 300);
  EXPECT_EQ(stats.rejected_ratio + stats.rejected_mutual + stats.rejected_distance, 200);
  for (const auto& x : *m) {
    EXPECT_FLOAT_EQ(x.distance, 12.0f) << "exactly 12 bits were flipped";
    EXPECT_GT(x.second_distance, 60.0f);
  }
  // Sorted by query index.
  for (size_t i = 1; i < m->size(); ++i) EXPECT_LT((*m)[i - 1].query, (*m)[i].query);
}

TEST(MatchDescriptors, L2FindsTrueCorrespondencesAndRejectsOutliers) {
  const MatchProblem p = FloatProblem(800, 500, 300, 64, 0.02f, 11);
  auto m = MatchDescriptors(p.query, p.train, cv::NORM_L2);
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  ExpectExactlyTheTruth(*m, p);
}

// Nearest neighbours and distances agree with cv::norm for every descriptor
// width the kernels specialize (1, 2, 4, 8 words) and odd widths.
TEST(MatchDescriptors, AgreesWithBruteForceReference) {
  std::mt19937 rng(3);
  MatcherOptions all;
  all.ratio = 1.0;
  all.mutual_check = false;
  for (int bytes : {3, 8, 13, 16, 32, 61, 64, 100}) {
    SCOPED_TRACE("bytes " + std::to_string(bytes));
    const cv::Mat q = RandomBinary(70, bytes, rng), t = RandomBinary(130, bytes, rng);
    auto m = MatchDescriptors(q, t, cv::NORM_HAMMING, all);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    std::vector<int> got(q.rows, -2);
    for (const auto& x : *m) got[x.query] = x.train;
    for (int i = 0; i < q.rows; ++i) {
      const Nn r = ReferenceNn(q.row(i), t, cv::NORM_HAMMING);
      if (r.d1 == r.d2) {
        EXPECT_EQ(got[i], -2) << "a tie must fail the ratio test (ratio 1 is strict)";
        continue;
      }
      ASSERT_EQ(got[i], r.best) << "query " << i;
      const auto it = std::find_if(m->begin(), m->end(), [&](auto& x) { return x.query == i; });
      EXPECT_EQ(it->distance, r.d1);
      EXPECT_EQ(it->second_distance, r.d2);
    }
  }
  for (int dim : {2, 7, 64, 128}) {
    SCOPED_TRACE("floats " + std::to_string(dim));
    const cv::Mat q = RandomUnitFloat(90, dim, rng), t = RandomUnitFloat(110, dim, rng);
    auto m = MatchDescriptors(q, t, cv::NORM_L2, all);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    int compared = 0;
    for (const auto& x : *m) {
      const Nn r = ReferenceNn(q.row(x.query), t, cv::NORM_L2);
      if (r.d2 - r.d1 < 1e-4) continue;  // numerically ambiguous
      EXPECT_EQ(x.train, r.best) << "query " << x.query;
      EXPECT_NEAR(x.distance, r.d1, 1e-3);
      EXPECT_NEAR(x.second_distance, r.d2, 1e-3);
      ++compared;
    }
    EXPECT_GT(compared, 80);
  }
}

TEST(MatchDescriptors, RatioTestThreshold) {
  // One query, three train rows at Hamming distances 8, 10 and 64.
  cv::Mat q = cv::Mat::zeros(1, 16, CV_8U);
  cv::Mat t = cv::Mat::zeros(3, 16, CV_8U);
  t.at<uint8_t>(0, 0) = 0xFF;                               // 8 bits
  t.at<uint8_t>(1, 1) = 0xFF, t.at<uint8_t>(1, 2) = 0x03;   // 10 bits
  for (int j = 8; j < 16; ++j) t.at<uint8_t>(2, j) = 0xFF;  // 64 bits
  MatcherOptions o;
  o.ratio = 0.8;  // 8 < 0.8 * 10 is false
  auto m = MatchDescriptors(q, t, cv::NORM_HAMMING, o);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->empty());
  o.ratio = 0.81;  // 8 < 8.1
  m = MatchDescriptors(q, t, cv::NORM_HAMMING, o);
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->size(), 1u);
  EXPECT_EQ((*m)[0].train, 0);
  EXPECT_EQ((*m)[0].distance, 8.0f);
  EXPECT_EQ((*m)[0].second_distance, 10.0f);
  // The absolute cap.
  o.max_distance = 7;
  MatchStats s;
  m = MatchDescriptors(q, t, cv::NORM_HAMMING, o, &s);
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->empty());
  EXPECT_EQ(s.rejected_distance, 1);
  // A single train row has no second neighbour: the ratio test passes.
  o = MatcherOptions{};
  m = MatchDescriptors(q, t.row(1), cv::NORM_HAMMING, o);
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->size(), 1u);
  EXPECT_TRUE(std::isinf((*m)[0].second_distance));
}

TEST(MatchDescriptors, MutualCheckKeepsOnlyTheCloserQuery) {
  // Two queries whose nearest train row is row 0; query 1 is closer.
  cv::Mat t = cv::Mat::zeros(2, 8, CV_8U);
  for (int j = 4; j < 8; ++j) t.at<uint8_t>(1, j) = 0xFF;  // far from both queries
  cv::Mat q = cv::Mat::zeros(2, 8, CV_8U);
  q.at<uint8_t>(0, 0) = 0x0F;  // 4 bits from row 0
  q.at<uint8_t>(1, 0) = 0x01;  // 1 bit from row 0
  MatcherOptions o;
  MatchStats s;
  auto m = MatchDescriptors(q, t, cv::NORM_HAMMING, o, &s);
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->size(), 1u);
  EXPECT_EQ((*m)[0].query, 1);
  EXPECT_EQ((*m)[0].train, 0);
  EXPECT_EQ(s.rejected_mutual, 1);
  o.mutual_check = false;
  m = MatchDescriptors(q, t, cv::NORM_HAMMING, o);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->size(), 2u);
}

TEST(MatchDescriptors, ResultDoesNotDependOnThreads) {
  const MatchProblem pb = BinaryProblem(1000, 600, 400, 32, 20, 5);
  const MatchProblem pf = FloatProblem(1000, 600, 400, 64, 0.05f, 6);
  for (const auto* p : {&pb, &pf}) {
    const int norm = p->query.depth() == CV_8U ? cv::NORM_HAMMING : cv::NORM_L2;
    MatcherOptions one;
    one.threads = 1;
    MatcherOptions many;
    many.threads = 7;
    auto a = MatchDescriptors(p->query, p->train, norm, one);
    auto b = MatchDescriptors(p->query, p->train, norm, many);
    ASSERT_TRUE(a.ok() && b.ok());
    ASSERT_EQ(a->size(), b->size());
    for (size_t i = 0; i < a->size(); ++i) {
      EXPECT_EQ((*a)[i].query, (*b)[i].query);
      EXPECT_EQ((*a)[i].train, (*b)[i].train);
      EXPECT_EQ((*a)[i].distance, (*b)[i].distance);
    }
  }
}

TEST(MatchDescriptors, NonContinuousInputs) {
  std::mt19937 rng(9);
  const cv::Mat big = RandomUnitFloat(100, 80, rng);
  const cv::Mat q = big(cv::Rect(0, 0, 64, 40));  // a view: not continuous
  const cv::Mat t = big(cv::Rect(0, 20, 64, 80));
  ASSERT_FALSE(q.isContinuous());
  MatcherOptions o;
  o.ratio = 1.0;
  auto a = MatchDescriptors(q, t, cv::NORM_L2, o);
  auto b = MatchDescriptors(q.clone(), t.clone(), cv::NORM_L2, o);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->size(), b->size());
  // Rows 20..39 of q are rows 0..19 of t.
  int exact = 0;
  for (const auto& m : *a)
    if (m.query >= 20 && m.train == m.query - 20 && m.distance < 1e-3f) ++exact;
  EXPECT_EQ(exact, 20);
}

TEST(MatchDescriptors, RejectsBadInputs) {
  const cv::Mat b8 = cv::Mat::zeros(4, 32, CV_8U), f32 = cv::Mat::zeros(4, 32, CV_32F);
  EXPECT_EQ(MatchDescriptors(b8, b8, cv::NORM_L2).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MatchDescriptors(f32, f32, cv::NORM_HAMMING).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(MatchDescriptors(b8, b8, cv::NORM_L1).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MatchDescriptors(b8, cv::Mat::zeros(4, 16, CV_8U), cv::NORM_HAMMING).status().code(),
            StatusCode::kInvalidArgument);
  MatcherOptions o;
  o.ratio = 2;
  EXPECT_EQ(MatchDescriptors(b8, b8, cv::NORM_HAMMING, o).status().code(),
            StatusCode::kInvalidArgument);
  // Empty sets are not an error.
  auto e = MatchDescriptors(cv::Mat(), b8, cv::NORM_HAMMING);
  ASSERT_TRUE(e.ok());
  EXPECT_TRUE(e->empty());
  FeatureSet a, b;
  a.norm_type = cv::NORM_HAMMING;
  b.norm_type = cv::NORM_L2;
  a.descriptors = b8;
  a.keypoints.resize(4);
  b.descriptors = f32;
  b.keypoints.resize(4);
  EXPECT_EQ(MatchFeatures(a, b).status().code(), StatusCode::kInvalidArgument);
  b = a;
  b.keypoints.resize(3);
  EXPECT_EQ(MatchFeatures(a, b).status().code(), StatusCode::kInvalidArgument);
}

// ---- Geometry ------------------------------------------------------------------

Camera RadtanCamera() {
  return *Camera::Create(640, 480, 460.0, 455.0, 322.0, 241.0, DistortionModel::kRadtan,
                         Vec4(-0.28, 0.07, 2e-4, -1e-4));
}
Camera FisheyeCamera() {
  return *Camera::Create(424, 240, 215.0, 216.0, 211.0, 119.0, DistortionModel::kEquidistant,
                         Vec4(0.01, -0.005, 0.002, -0.0005));
}

struct Scene {
  std::vector<Vec3> p_query;  // points in the query camera frame
  std::vector<Vec2> uv_query, uv_train;
};

/// Points in front of both cameras that project inside both images.
Scene MakeScene(const Camera& cq, const Camera& ct, const SE3d& T_query_train, int n,
                uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const SE3d T_train_query = T_query_train.inverse();
  Scene s;
  while (static_cast<int>(s.p_query.size()) < n) {
    const Vec2 px(u(rng) * (cq.width() - 1), u(rng) * (cq.height() - 1));
    Vec3 bearing;
    if (!cq.Unproject(px, &bearing)) continue;
    const Vec3 p_q = bearing / bearing.z() * (1.0 + 6.0 * u(rng));
    Vec2 uq, ut;
    if (!cq.Project(p_q, &uq) || !ct.Project(T_train_query * p_q, &ut)) continue;
    if (!cq.InImage(uq) || !ct.InImage(ut)) continue;
    s.p_query.push_back(p_q);
    s.uv_query.push_back(uq);
    s.uv_train.push_back(ut);
  }
  return s;
}

TEST(EpipolarCheck, ExactCorrespondencesHaveZeroErrorAndOffsetsAreMeasured) {
  const Camera cq = RadtanCamera(), ct = FisheyeCamera();
  // The render camera 10 cm to the right of the live camera, slightly rotated.
  const SE3d T_query_train(ExpQuat(Vec3(0.02, -0.03, 0.01)), Vec3(0.10, 0.004, -0.01));
  const Scene s = MakeScene(cq, ct, T_query_train, 200, 1);
  auto r = CheckEpipolarKnownPose(s.uv_query, cq, s.uv_train, ct, T_query_train);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->pure_rotation);
  EXPECT_EQ(r->num_inliers, 200);
  for (double e : r->errors_px) EXPECT_LT(e, 1e-6);

  // Moving the train point perpendicular to its epipolar line by 5 undistorted
  // pixels gives a 5 px error in the train image (a lower bound of the
  // symmetric error), and is rejected at 2 px.
  const Mat3& F = r->F_query_train;
  std::vector<Vec2> shifted = s.uv_train;
  std::vector<double> expected_train_px(s.uv_train.size());
  int moved = 0;
  for (size_t i = 0; i < shifted.size(); ++i) {
    Vec2 xq, xt;
    ASSERT_TRUE(cq.UndistortToNormalized(s.uv_query[i], &xq));
    ASSERT_TRUE(ct.UndistortToNormalized(s.uv_train[i], &xt));
    const Vec2 uq(cq.fx() * xq.x() + cq.cx(), cq.fy() * xq.y() + cq.cy());
    const Vec2 ut(ct.fx() * xt.x() + ct.cx(), ct.fy() * xt.y() + ct.cy());
    const Vec3 l = F.transpose() * uq.homogeneous();
    const Vec2 n = Vec2(l.x(), l.y()).normalized();
    const Vec2 ut2 = ut + 5.0 * n;
    // Back to distorted pixels of the train camera.
    const Vec2 x2((ut2.x() - ct.cx()) / ct.fx(), (ut2.y() - ct.cy()) / ct.fy());
    shifted[i] = ct.DistortNormalized(x2);
    ++moved;
  }
  auto r2 = CheckEpipolarKnownPose(s.uv_query, cq, shifted, ct, T_query_train);
  ASSERT_TRUE(r2.ok());
  EXPECT_EQ(r2->num_inliers, 0);
  for (double e : r2->errors_px) EXPECT_GE(e, 5.0 - 1e-6);
  EXPECT_EQ(moved, 200);

  // Sliding along the epipolar line is invisible to the check (the known
  // limitation of a two-view constraint).
  std::vector<Vec2> slid = s.uv_train;
  for (size_t i = 0; i < slid.size(); ++i) {
    Vec2 xq, xt;
    ASSERT_TRUE(cq.UndistortToNormalized(s.uv_query[i], &xq));
    ASSERT_TRUE(ct.UndistortToNormalized(s.uv_train[i], &xt));
    const Vec2 uq(cq.fx() * xq.x() + cq.cx(), cq.fy() * xq.y() + cq.cy());
    const Vec2 ut(ct.fx() * xt.x() + ct.cx(), ct.fy() * xt.y() + ct.cy());
    const Vec3 l = F.transpose() * uq.homogeneous();
    const Vec2 dir(-l.y(), l.x());
    const Vec2 ut2 = ut + 3.0 * dir.normalized();
    slid[i] =
        ct.DistortNormalized(Vec2((ut2.x() - ct.cx()) / ct.fx(), (ut2.y() - ct.cy()) / ct.fy()));
  }
  auto r3 = CheckEpipolarKnownPose(s.uv_query, cq, slid, ct, T_query_train);
  ASSERT_TRUE(r3.ok());
  for (double e : r3->errors_px) EXPECT_LT(e, 1e-6);
}

TEST(EpipolarCheck, SeparatesInliersFromOutliersWithNoise) {
  const Camera cq = RadtanCamera(), ct = RadtanCamera().Scaled(0.5);
  const SE3d T_query_train(ExpQuat(Vec3(0.0, 0.05, 0.0)), Vec3(0.10, 0.0, 0.0));
  Scene s = MakeScene(cq, ct, T_query_train, 300, 2);
  std::mt19937 rng(4);
  std::normal_distribution<double> noise(0.0, 0.25);
  std::uniform_real_distribution<double> ux(0, ct.width() - 1), uy(0, ct.height() - 1);
  std::vector<int> is_outlier(s.uv_train.size(), 0);
  for (size_t i = 0; i < s.uv_train.size(); ++i) {
    if (i % 4 == 0) {
      s.uv_train[i] = Vec2(ux(rng), uy(rng));  // a wrong match anywhere in the image
      is_outlier[i] = 1;
    } else {
      s.uv_query[i] += Vec2(noise(rng), noise(rng));
      s.uv_train[i] += Vec2(noise(rng), noise(rng));
    }
  }
  EpipolarCheckOptions o;
  o.max_error_px = 2.0;
  auto r = CheckEpipolarKnownPose(s.uv_query, cq, s.uv_train, ct, T_query_train, o);
  ASSERT_TRUE(r.ok());
  int inliers_kept = 0, outliers_kept = 0, true_inliers = 0, outliers = 0;
  for (size_t i = 0; i < is_outlier.size(); ++i) {
    if (is_outlier[i]) {
      ++outliers;
      outliers_kept += r->inliers[i];
    } else {
      ++true_inliers;
      inliers_kept += r->inliers[i];
    }
  }
  EXPECT_EQ(inliers_kept, true_inliers) << "0.25 px noise must pass a 2 px check";
  // A random pixel lands within 2 px of a ~700 px long line with probability
  // ~ 4 px * 700 px / (320 * 240 px^2) ~ 4%.
  EXPECT_LE(outliers_kept, outliers / 10);
  EXPECT_EQ(r->num_inliers, inliers_kept + outliers_kept);
}

TEST(EpipolarCheck, PureRotationUsesTransferError) {
  const Camera c = RadtanCamera();
  const SE3d T_query_train(ExpQuat(Vec3(0.05, -0.02, 0.1)), Vec3::Zero());
  const Scene s = MakeScene(c, c, T_query_train, 100, 3);
  auto r = CheckEpipolarKnownPose(s.uv_query, c, s.uv_train, c, T_query_train);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->pure_rotation);
  EXPECT_EQ(r->num_inliers, 100);
  for (double e : r->errors_px) EXPECT_LT(e, 1e-6);
  std::vector<Vec2> moved = s.uv_train;
  for (auto& u : moved) u += Vec2(3.0, 0.0);  // 3 distorted px, >2 undistorted px near centre
  auto r2 = CheckEpipolarKnownPose(s.uv_query, c, moved, c, T_query_train);
  ASSERT_TRUE(r2.ok());
  for (double e : r2->errors_px) EXPECT_GT(e, 2.5);
}

TEST(EpipolarCheck, KeypointOverloadAndErrors) {
  const Camera c = RadtanCamera();
  const SE3d T(Quat::Identity(), Vec3(0.1, 0, 0));
  const Scene s = MakeScene(c, c, T, 20, 5);
  std::vector<cv::KeyPoint> kq, kt;
  for (size_t i = 0; i < s.uv_query.size(); ++i) {
    kq.emplace_back(static_cast<float>(s.uv_query[i].x()), static_cast<float>(s.uv_query[i].y()),
                    8.f);
    kt.emplace_back(static_cast<float>(s.uv_train[i].x()), static_cast<float>(s.uv_train[i].y()),
                    8.f);
  }
  std::vector<DescriptorMatch> matches;
  for (int i = 0; i < 20; ++i) matches.push_back({i, (i + 1) % 20, 0.f, 1.f});  // all wrong
  for (int i = 0; i < 20; ++i) matches.push_back({i, i, 0.f, 1.f});             // all right
  auto r = CheckEpipolarKnownPose(kq, c, kt, c, matches, T);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->inliers.size(), 40u);
  for (int i = 20; i < 40; ++i) EXPECT_EQ(r->inliers[i], 1) << i;  // float keypoints: ~1e-4 px
  const auto kept = SelectInliers(matches, r->inliers);
  EXPECT_GE(kept.size(), 20u);
  EXPECT_LE(kept.size(), 23u);

  matches.push_back({0, 20, 0.f, 1.f});
  auto bad = CheckEpipolarKnownPose(kq, c, kt, c, matches, T);
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("matches[40]"), std::string::npos)
      << bad.status().message();
  std::vector<Vec2> one(1, Vec2(1, 1));
  EXPECT_EQ(CheckEpipolarKnownPose(one, c, {}, c, T).status().code(), StatusCode::kInvalidArgument);
  EpipolarCheckOptions o;
  o.max_error_px = -1;
  EXPECT_EQ(CheckEpipolarKnownPose(one, c, one, c, T, o).status().code(),
            StatusCode::kInvalidArgument);
  // A point that cannot be undistorted is an outlier with infinite error.
  std::vector<Vec2> nan(1, Vec2(std::nan(""), 3.0));
  auto rn = CheckEpipolarKnownPose(nan, c, one, c, T);
  ASSERT_TRUE(rn.ok());
  EXPECT_EQ(rn->inliers[0], 0);
  EXPECT_TRUE(std::isinf(rn->errors_px[0]));
}

TEST(FundamentalRansac, RecoversTheGeometryWithoutThePose) {
  const Camera cq = RadtanCamera(), ct = RadtanCamera();
  const SE3d T_query_train(ExpQuat(Vec3(0.01, 0.08, -0.02)), Vec3(0.25, 0.03, 0.05));
  Scene s = MakeScene(cq, ct, T_query_train, 200, 6);
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0.0, 0.2);
  std::uniform_real_distribution<double> ux(0, ct.width() - 1), uy(0, ct.height() - 1);
  std::vector<int> is_outlier(s.uv_train.size(), 0);
  for (size_t i = 0; i < s.uv_train.size(); ++i) {
    if (i % 10 < 3) {  // 30 % outliers
      s.uv_train[i] = Vec2(ux(rng), uy(rng));
      is_outlier[i] = 1;
    } else {
      s.uv_train[i] += Vec2(noise(rng), noise(rng));
    }
  }
  // Ground truth of what a correct geometric check should say: the error of
  // each correspondence under the TRUE fundamental matrix. An F estimated from
  // noisy points deviates by a few pixels far from its support, so only gross
  // outliers (> 8 px from the true line) must be rejected.
  auto truth = CheckEpipolarKnownPose(s.uv_query, cq, s.uv_train, ct, T_query_train);
  ASSERT_TRUE(truth.ok());
  FundamentalRansacOptions o;
  o.threshold_px = 1.5;
  auto r = CheckFundamentalRansac(s.uv_query, cq, s.uv_train, ct, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  int inliers_found = 0, true_inliers = 0, gross_outliers_kept = 0;
  for (size_t i = 0; i < is_outlier.size(); ++i) {
    if (!is_outlier[i]) {
      ++true_inliers;
      inliers_found += r->inliers[i];
    } else if (truth->errors_px[i] > 8.0) {
      gross_outliers_kept += r->inliers[i];
    }
  }
  EXPECT_GE(inliers_found, true_inliers * 95 / 100);
  EXPECT_EQ(gross_outliers_kept, 0);
  // Deterministic: the same call gives the same answer.
  auto r2 = CheckFundamentalRansac(s.uv_query, cq, s.uv_train, ct, o);
  ASSERT_TRUE(r2.ok());
  EXPECT_EQ(r->inliers, r2->inliers);

  // Too few correspondences.
  std::vector<Vec2> q7(s.uv_query.begin(), s.uv_query.begin() + 7);
  std::vector<Vec2> t7(s.uv_train.begin(), s.uv_train.begin() + 7);
  EXPECT_EQ(CheckFundamentalRansac(q7, cq, t7, ct).status().code(),
            StatusCode::kFailedPrecondition);
}

TEST(SymmetricEpipolarError, MatchesHandComputedDistances) {
  // Pure x-translation with identity intrinsics: F = [t]x, epipolar lines are
  // horizontal (v = const), and the error is the vertical offset.
  Mat3 F = Skew(Vec3(1, 0, 0));
  EXPECT_NEAR(SymmetricEpipolarErrorPx(F, Vec2(10, 5), Vec2(3, 5)), 0.0, 1e-12);
  EXPECT_NEAR(SymmetricEpipolarErrorPx(F, Vec2(10, 5), Vec2(3, 7.5)), 2.5, 1e-12);
  EXPECT_TRUE(std::isinf(SymmetricEpipolarErrorPx(Mat3::Zero(), Vec2(1, 1), Vec2(2, 2))));
}

}  // namespace
}  // namespace nerfvins
