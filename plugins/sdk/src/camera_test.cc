#include "nerfvins/sdk/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <random>
#include <vector>

#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

using testkit::NumericalJacobian;

// The AR-table RealSense D455 (Kalibr, shared/data/calib/ar_table_d455).
Camera D455() {
  auto cam = Camera::Create(848, 480, 416.85223429743274, 414.92069080087543, 421.02459311003213,
                            237.76180565241077, DistortionModel::kRadtan,
                            Vec4(-0.045761895748285604, 0.03423951132164367,
                                 -0.00040139057556727315, 0.000431371425853453));
  EXPECT_TRUE(cam.ok()) << cam.status().ToString();
  return *cam;
}

// EuRoC cam0: strong barrel distortion (k1 = -0.28).
Camera Euroc() {
  auto cam = Camera::Create(752, 480, 458.654, 457.296, 367.215, 248.375, DistortionModel::kRadtan,
                            Vec4(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05));
  EXPECT_TRUE(cam.ok()) << cam.status().ToString();
  return *cam;
}

// A wide fisheye: 640x480 with f = 290, so the image corners lie ~87 degrees
// off the optical axis (tan(theta) ~ 17): the hard case for undistortion.
Camera WideFisheye() {
  auto cam = Camera::Create(640, 480, 290.0, 290.0, 319.5, 239.5, DistortionModel::kEquidistant,
                            Vec4(-0.0073, 0.046, -0.044, 0.0078));
  EXPECT_TRUE(cam.ok()) << cam.status().ToString();
  return *cam;
}

// Same lens at f = 285: the image corners see rays beyond 90 degrees, which no
// point in front of the camera (Z > 0) projects to.
Camera FisheyeBeyondHemisphere() {
  auto cam = Camera::Create(640, 480, 285.0, 285.0, 319.5, 239.5, DistortionModel::kEquidistant,
                            Vec4(-0.0073, 0.046, -0.044, 0.0078));
  EXPECT_TRUE(cam.ok()) << cam.status().ToString();
  return *cam;
}

struct NamedCamera {
  const char* name;
  Camera cam;
};

std::vector<NamedCamera> AllCameras() {
  auto none =
      Camera::Create(640, 480, 400.0, 410.0, 320.2, 239.7, DistortionModel::kNone, Vec4::Zero());
  EXPECT_TRUE(none.ok());
  return {{"d455_radtan", D455()},
          {"euroc_radtan", Euroc()},
          {"wide_fisheye", WideFisheye()},
          {"none", *none}};
}

// Pixels spread over the whole image: random, the four corners (pixel
// centres and outer pixel edges), the edge midpoints and the principal point.
std::vector<Vec2> TestPixels(const Camera& cam, int n_random, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-0.5, cam.width() - 0.5);
  std::uniform_real_distribution<double> V(-0.5, cam.height() - 0.5);
  std::vector<Vec2> px;
  for (int i = 0; i < n_random; ++i) px.emplace_back(U(rng), V(rng));
  const double w = cam.width(), h = cam.height();
  for (double u : {-0.5, 0.0, w - 1.0, w - 0.5})
    for (double v : {-0.5, 0.0, h - 1.0, h - 0.5}) px.emplace_back(u, v);
  px.emplace_back(0.5 * (w - 1), 0.0);
  px.emplace_back(0.0, 0.5 * (h - 1));
  px.emplace_back(cam.cx(), cam.cy());
  return px;
}

// Normalized points near the optical axis (r from 0 to 1e-3, both sides of the
// equidistant series threshold).
std::vector<Vec2> NearAxisNormalized() {
  std::vector<Vec2> xy = {Vec2(0, 0),        Vec2(1e-12, 0),       Vec2(0, -1e-9),
                          Vec2(3e-8, -4e-8), Vec2(0.7e-5, 0.7e-5), Vec2(0.99e-5, 0),
                          Vec2(1.01e-5, 0),  Vec2(-2e-5, 1e-5),    Vec2(1e-4, -3e-4),
                          Vec2(1e-3, 2e-3)};
  return xy;
}

Eigen::VectorXd ToX(const Vec3& p) { return p; }

TEST(DistortionModel, ParseAcceptsKalibrAndAliasesCaseInsensitive) {
  const std::vector<std::pair<std::string, DistortionModel>> cases = {
      {"radtan", DistortionModel::kRadtan},
      {"RadTan", DistortionModel::kRadtan},
      {"radial-tangential", DistortionModel::kRadtan},
      {"equidistant", DistortionModel::kEquidistant},
      {"EQUI", DistortionModel::kEquidistant},
      {"fisheye", DistortionModel::kEquidistant},
      {"FishEye", DistortionModel::kEquidistant},
      {"none", DistortionModel::kNone},
      {"Pinhole", DistortionModel::kNone}};
  for (const auto& [name, model] : cases) {
    auto r = ParseDistortionModel(name);
    ASSERT_TRUE(r.ok()) << name << ": " << r.status().ToString();
    EXPECT_EQ(*r, model) << name;
  }
  for (DistortionModel m :
       {DistortionModel::kNone, DistortionModel::kRadtan, DistortionModel::kEquidistant}) {
    auto r = ParseDistortionModel(DistortionModelName(m));
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(*r, m);
  }
  for (const std::string bad : {"", "omni", "radtan8", "equidistant "}) {
    auto r = ParseDistortionModel(bad);
    ASSERT_FALSE(r.ok()) << "'" << bad << "' was accepted";
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find("'" + bad + "'"), std::string::npos)
        << r.status().message();
  }
}

TEST(Camera, CreateRejectsBadValuesNamingFieldAndValue) {
  const Vec4 d = Vec4(-0.04, 0.03, 0.0, 0.0);
  struct Case {
    int w, h;
    double fx, fy, cx, cy;
    DistortionModel model;
    Vec4 dist;
    std::string field, value;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<Case> cases = {
      {0, 480, 400, 400, 320, 240, DistortionModel::kRadtan, d, "camera.width", "0"},
      {640, -2, 400, 400, 320, 240, DistortionModel::kRadtan, d, "camera.height", "-2"},
      {640, 480, -3, 400, 320, 240, DistortionModel::kRadtan, d, "camera.fx", "-3"},
      {640, 480, 0, 400, 320, 240, DistortionModel::kRadtan, d, "camera.fx", "0"},
      {640, 480, 400, nan, 320, 240, DistortionModel::kRadtan, d, "camera.fy", "nan"},
      {640, 480, 400, 400, inf, 240, DistortionModel::kRadtan, d, "camera.cx", "inf"},
      {640, 480, 400, 400, 320, -inf, DistortionModel::kRadtan, d, "camera.cy", "-inf"},
      {640, 480, 400, 400, 320, 240, DistortionModel::kEquidistant, Vec4(0, nan, 0, 0),
       "camera.distortion[1]", "nan"},
      {640, 480, 400, 400, 320, 240, DistortionModel::kNone, Vec4(0, 0, 0.1, 0),
       "camera.distortion[2]", "0.1"},
      {640, 480, 400, 400, 320, 240, static_cast<DistortionModel>(7), d, "camera.model", "7"},
  };
  for (const Case& c : cases) {
    auto r = Camera::Create(c.w, c.h, c.fx, c.fy, c.cx, c.cy, c.model, c.dist);
    ASSERT_FALSE(r.ok()) << c.field;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    const std::string& msg = r.status().message();
    EXPECT_NE(msg.find(c.field), std::string::npos) << msg;
    EXPECT_NE(msg.find("got " + c.value), std::string::npos) << msg;
  }
  auto ok = Camera::Create(640, 480, 400, 400, -10, 900, DistortionModel::kRadtan, d);
  ASSERT_TRUE(ok.ok()) << "a principal point outside the image is legal";
  EXPECT_EQ(ok->width(), 640);
  EXPECT_EQ(ok->params()[4], -0.04);
  EXPECT_EQ(ok->model(), DistortionModel::kRadtan);
}

TEST(Camera, MatchesOpenCvRadtanProjection) {
  for (const Camera& cam : {D455(), Euroc()}) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(-0.9, 0.9);
    std::vector<cv::Point3d> pts;
    for (int i = 0; i < 200; ++i) pts.emplace_back(U(rng), 0.6 * U(rng), 1.0);
    cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
    const Vec4 d = cam.distortion();
    std::vector<double> dist = {d[0], d[1], d[2], d[3]};
    std::vector<cv::Point2d> cv_px;
    cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, cv_px);
    for (size_t i = 0; i < pts.size(); ++i) {
      Vec2 uv;
      ASSERT_TRUE(cam.Project(Vec3(pts[i].x, pts[i].y, pts[i].z), &uv));
      EXPECT_NEAR(uv.x(), cv_px[i].x, 1e-9);
      EXPECT_NEAR(uv.y(), cv_px[i].y, 1e-9);
    }
  }
}

TEST(Camera, MatchesOpenCvFisheyeProjection) {
  const Camera cam = WideFisheye();
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> U(-6.0, 6.0);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 200; ++i) pts.emplace_back(U(rng), U(rng), 1.0);
  pts.emplace_back(1e-7, -2e-7, 1.0);  // near the optical axis
  cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  const Vec4 d = cam.distortion();
  cv::Vec4d dist(d[0], d[1], d[2], d[3]);
  std::vector<cv::Point2d> cv_px;
  cv::fisheye::projectPoints(pts, cv_px, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist);
  for (size_t i = 0; i < pts.size(); ++i) {
    Vec2 uv;
    ASSERT_TRUE(cam.Project(Vec3(pts[i].x, pts[i].y, pts[i].z), &uv));
    EXPECT_NEAR(uv.x(), cv_px[i].x, 1e-8) << i;
    EXPECT_NEAR(uv.y(), cv_px[i].y, 1e-8) << i;
  }
}

// d_uv_d_p and d_uv_d_params of Project against central differences, at random
// points over the whole image (depths 0.3 .. 20 m) and near the optical axis.
TEST(Camera, ProjectJacobiansMatchCentralDifferences) {
  for (const auto& [name, cam] : AllCameras()) {
    SCOPED_TRACE(name);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> depth(0.3, 20.0);
    std::vector<Vec3> points;
    for (const Vec2& px : TestPixels(cam, 300, 12)) {
      Vec3 b;
      ASSERT_TRUE(cam.Unproject(px, &b)) << px.transpose();
      points.push_back(b / b.z() * depth(rng));
    }
    for (const Vec2& xy : NearAxisNormalized()) points.push_back(Vec3(xy.x(), xy.y(), 1.0) * 2.5);
    for (const Vec3& p : points) {
      SCOPED_TRACE(::testing::Message() << "p_cam = " << p.transpose());
      Vec2 uv;
      Mat23 J_p;
      Mat28 J_k;
      ASSERT_TRUE(cam.Project(p, &uv, &J_p, &J_k));
      // Step scaled with depth, so it is a constant relative change of the ray.
      const double h = 1e-6 * p.z();
      const Eigen::MatrixXd J_p_num = NumericalJacobian(
          [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
            Vec2 out;
            EXPECT_TRUE(cam.Project(Vec3(x), &out));
            return out;
          },
          ToX(p), h);
      EXPECT_MATRIX_NEAR(J_p, J_p_num, 1e-6 * (1.0 + J_p_num.cwiseAbs().maxCoeff()));
      const Eigen::MatrixXd J_k_num = NumericalJacobian(
          [&](const Eigen::VectorXd& k) -> Eigen::VectorXd {
            Camera c = cam;
            c.set_params(Vec8(k));
            Vec2 out;
            EXPECT_TRUE(c.Project(p, &out));
            return out;
          },
          cam.params(), 1e-6);
      EXPECT_MATRIX_NEAR(J_k, J_k_num, 1e-6 * (1.0 + J_k_num.cwiseAbs().maxCoeff()));
      // The Jacobians do not change the projection itself.
      Vec2 uv_plain;
      ASSERT_TRUE(cam.Project(p, &uv_plain));
      EXPECT_EQ(uv, uv_plain);
    }
  }
}

TEST(Camera, DistortNormalizedJacobiansMatchCentralDifferences) {
  for (const auto& [name, cam] : AllCameras()) {
    SCOPED_TRACE(name);
    std::vector<Vec2> xys = NearAxisNormalized();
    for (const Vec2& px : TestPixels(cam, 200, 21)) {
      Vec2 xy;
      ASSERT_TRUE(cam.UndistortToNormalized(px, &xy));
      xys.push_back(xy);
    }
    for (const Vec2& xy : xys) {
      SCOPED_TRACE(::testing::Message() << "xy = " << xy.transpose());
      Mat2 J_xy;
      Mat28 J_k;
      const Vec2 uv = cam.DistortNormalized(xy, &J_xy, &J_k);
      ASSERT_TRUE(uv.allFinite());
      EXPECT_TRUE(J_xy.allFinite());
      EXPECT_TRUE(J_k.allFinite());
      EXPECT_EQ(uv, cam.DistortNormalized(xy));
      const double h = 1e-6 * std::max(1.0, xy.norm());
      const Eigen::MatrixXd J_xy_num = NumericalJacobian(
          [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return cam.DistortNormalized(x); },
          Eigen::VectorXd(xy), h);
      EXPECT_MATRIX_NEAR(J_xy, J_xy_num, 1e-6 * (1.0 + J_xy_num.cwiseAbs().maxCoeff()));
      const Eigen::MatrixXd J_k_num = NumericalJacobian(
          [&](const Eigen::VectorXd& k) -> Eigen::VectorXd {
            Camera c = cam;
            c.set_params(Vec8(k));
            return c.DistortNormalized(xy);
          },
          cam.params(), 1e-6);
      EXPECT_MATRIX_NEAR(J_k, J_k_num, 1e-6 * (1.0 + J_k_num.cwiseAbs().maxCoeff()));
    }
  }
}

// The equidistant model switches to its series below r = 1e-5. Values and
// Jacobians are continuous across the switch and exact on the axis itself.
TEST(Camera, EquidistantIsSmoothAtTheOpticalAxis) {
  const Camera cam = WideFisheye();
  Mat2 J0;
  Mat28 Jk0;
  const Vec2 uv0 = cam.DistortNormalized(Vec2::Zero(), &J0, &Jk0);
  EXPECT_MATRIX_NEAR(uv0, Vec2(cam.cx(), cam.cy()), 0.0);
  Mat2 J0_expected = Mat2::Zero();
  J0_expected.diagonal() << cam.fx(), cam.fy();
  EXPECT_MATRIX_NEAR(J0, J0_expected, 1e-12);
  EXPECT_MATRIX_NEAR(Jk0.rightCols<4>(), (Eigen::Matrix<double, 2, 4>::Zero()), 0.0);

  const Vec2 dir = Vec2(0.6, -0.8);
  Mat2 J_below, J_above;
  Mat28 Jk_below, Jk_above;
  const Vec2 uv_below = cam.DistortNormalized(0.999999e-5 * dir, &J_below, &Jk_below);
  const Vec2 uv_above = cam.DistortNormalized(1.000001e-5 * dir, &J_above, &Jk_above);
  // Across a step of 2e-11 in r the pixel moves by fx * 2e-11 = 6e-9 px.
  EXPECT_NEAR((uv_above - uv_below).norm(), cam.fx() * 2e-11, 1e-12);
  EXPECT_MATRIX_NEAR(J_below, J_above, 1e-9);
  EXPECT_MATRIX_NEAR(Jk_below, Jk_above, 1e-9);
  // theta_d / r -> 1: near the axis the fisheye is a pinhole to first order.
  const Vec2 xy = 3e-7 * dir;
  const Vec2 uv = cam.DistortNormalized(xy);
  EXPECT_NEAR(uv.x(), cam.fx() * xy.x() + cam.cx(), 1e-15 * cam.fx() + 1e-12);
  EXPECT_NEAR(uv.y(), cam.fy() * xy.y() + cam.cy(), 1e-15 * cam.fy() + 1e-12);
}

// pixel -> Unproject -> Project gives the pixel back (< 1e-6 px) on a dense
// grid covering the whole image, corners and outer edges included.
TEST(Camera, UnprojectProjectRoundTripOnDenseGrid) {
  for (const auto& [name, cam] : AllCameras()) {
    SCOPED_TRACE(name);
    std::vector<double> us, vs;
    for (double u = -0.5; u < cam.width(); u += 2.0) us.push_back(u);
    for (double v = -0.5; v < cam.height(); v += 2.0) vs.push_back(v);
    us.push_back(cam.width() - 1.0), us.push_back(cam.width() - 0.5);
    vs.push_back(cam.height() - 1.0), vs.push_back(cam.height() - 0.5);
    double max_err = 0.0, max_norm_err = 0.0;
    int failures = 0;
    for (double u : us) {
      for (double v : vs) {
        const Vec2 px(u, v);
        Vec3 bearing;
        if (!cam.Unproject(px, &bearing)) {
          if (++failures < 5) ADD_FAILURE() << "Unproject failed at " << px.transpose();
          continue;
        }
        max_norm_err = std::max(max_norm_err, std::abs(bearing.norm() - 1.0));
        EXPECT_GT(bearing.z(), 0.0);
        Vec2 uv;
        if (!cam.Project(bearing, &uv)) {
          if (++failures < 5) ADD_FAILURE() << "Project failed at " << px.transpose();
          continue;
        }
        max_err = std::max(max_err, (uv - px).norm());
      }
    }
    EXPECT_EQ(failures, 0);
    EXPECT_LT(max_err, 1e-6);
    EXPECT_LT(max_norm_err, 1e-14);
  }
}

// point -> Project -> Unproject gives the point's ray back; projecting the
// bearing reproduces the pixel.
TEST(Camera, ProjectUnprojectRoundTripFromPoints) {
  for (const auto& [name, cam] : AllCameras()) {
    SCOPED_TRACE(name);
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> U(-1.0, 1.0);
    std::uniform_real_distribution<double> depth(0.2, 50.0);
    int n_in_image = 0;
    for (int i = 0; i < 2000; ++i) {
      const Vec3 p = Vec3(2.0 * U(rng), 1.5 * U(rng), 1.0) * depth(rng);
      Vec2 uv;
      ASSERT_TRUE(cam.Project(p, &uv));
      if (!cam.InImage(uv)) continue;
      ++n_in_image;
      Vec3 b;
      ASSERT_TRUE(cam.Unproject(uv, &b)) << uv.transpose();
      EXPECT_LT(b.cross(p.normalized()).norm(), 1e-9) << uv.transpose();
      EXPECT_GT(b.dot(p), 0.0);
      Vec2 uv2;
      ASSERT_TRUE(cam.Project(b, &uv2));
      EXPECT_LT((uv2 - uv).norm(), 1e-6);
    }
    EXPECT_GT(n_in_image, 300);
  }
}

TEST(Camera, UndistortReportsPixelsOutsideTheModel) {
  // Corners of the f = 285 fisheye see rays beyond 90 degrees: no Z > 0 point
  // maps there, so undistortion must fail rather than return garbage.
  const Camera cam = FisheyeBeyondHemisphere();
  Vec2 xy;
  Vec3 b;
  EXPECT_FALSE(cam.UndistortToNormalized(Vec2(-0.5, -0.5), &xy));
  EXPECT_FALSE(cam.Unproject(Vec2(639.5, 479.5), &b));
  // The edge midpoints are well inside the hemisphere and still work.
  ASSERT_TRUE(cam.Unproject(Vec2(-0.5, 239.5), &b));
  Vec2 uv;
  ASSERT_TRUE(cam.Project(b, &uv));
  EXPECT_LT((uv - Vec2(-0.5, 239.5)).norm(), 1e-6);
  EXPECT_NEAR(b.norm(), 1.0, 1e-14);

  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(D455().UndistortToNormalized(Vec2(nan, 10.0), &xy));
  EXPECT_FALSE(D455().Unproject(Vec2(10.0, std::numeric_limits<double>::infinity()), &b));
  EXPECT_FALSE(Camera().Unproject(Vec2(1.0, 1.0), &b)) << "a default camera is invalid";
}

// r_d(r) = r (1 - 0.5 r^2) rises to 0.544 at r = 0.816 and then folds back:
// pixels beyond the fold have no preimage and must be reported, pixels inside
// it must resolve to the unfolded branch (r < 0.816).
TEST(Camera, RadtanUndistortStaysOnTheInvertibleBranch) {
  auto cam = Camera::Create(1000, 1000, 500.0, 500.0, 499.5, 499.5, DistortionModel::kRadtan,
                            Vec4(-0.5, 0.0, 0.0, 0.0));
  ASSERT_TRUE(cam.ok());
  const double r_fold = std::sqrt(2.0 / 3.0);
  const double rd_max = r_fold * (1.0 - 0.5 * r_fold * r_fold);
  Vec2 xy;
  for (double rd : {0.1, 0.3, 0.5, 0.54}) {
    const Vec2 uv(499.5 + 500.0 * rd * 0.6, 499.5 + 500.0 * rd * 0.8);
    ASSERT_TRUE(cam->UndistortToNormalized(uv, &xy)) << rd;
    EXPECT_LT(xy.norm(), r_fold) << rd;
    EXPECT_LT((cam->DistortNormalized(xy) - uv).norm(), 1e-9);
  }
  for (double rd : {rd_max + 1e-3, 0.6, 0.9}) {
    const Vec2 uv(499.5 + 500.0 * rd * 0.6, 499.5 + 500.0 * rd * 0.8);
    EXPECT_FALSE(cam->UndistortToNormalized(uv, &xy)) << rd << " -> " << xy.transpose();
  }
}

TEST(Camera, UndistortMatchesOpenCv) {
  const Camera cam = Euroc();
  std::vector<cv::Point2d> px, cv_xy;
  for (const Vec2& p : TestPixels(cam, 100, 41)) px.emplace_back(p.x(), p.y());
  cv::Matx33d K(cam.fx(), 0, cam.cx(), 0, cam.fy(), cam.cy(), 0, 0, 1);
  const Vec4 d = cam.distortion();
  std::vector<double> dist = {d[0], d[1], d[2], d[3]};
  // OpenCV's iterative undistortion, run to convergence for a reference.
  cv::undistortPoints(
      px, cv_xy, K, dist, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 1000, 1e-15));
  for (size_t i = 0; i < px.size(); ++i) {
    Vec2 xy;
    ASSERT_TRUE(cam.UndistortToNormalized(Vec2(px[i].x, px[i].y), &xy));
    EXPECT_NEAR(xy.x(), cv_xy[i].x, 1e-7) << px[i];
    EXPECT_NEAR(xy.y(), cv_xy[i].y, 1e-7) << px[i];
  }
}

TEST(Camera, ProjectRejectsPointsNotInFront) {
  const Camera cam = D455();
  const Vec2 sentinel(-123.0, 456.0);
  Mat23 J_p = Mat23::Constant(7.0);
  Mat28 J_k = Mat28::Constant(7.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Vec3& p : {Vec3(0.1, 0.2, 0.0), Vec3(0.1, 0.2, -1.0), Vec3(0.0, 0.0, -1e-3),
                        Vec3(0.1, 0.2, 5e-7), Vec3(nan, 0.0, 1.0), Vec3(0.0, 0.0, nan)}) {
    Vec2 uv = sentinel;
    EXPECT_FALSE(cam.Project(p, &uv, &J_p, &J_k)) << p.transpose();
    EXPECT_EQ(uv, sentinel) << "outputs must be untouched";
    EXPECT_EQ(J_p, Mat23::Constant(7.0));
    EXPECT_EQ(J_k, Mat28::Constant(7.0));
  }
  Vec2 uv;
  EXPECT_TRUE(cam.Project(Vec3(0.1, 0.2, 5e-7), &uv, nullptr, nullptr, 1e-7))
      << "min_depth is configurable";
  EXPECT_FALSE(cam.Project(Vec3(0.1, 0.2, 1.0), &uv, nullptr, nullptr, 2.0));
  ASSERT_TRUE(cam.Project(Vec3(0.0, 0.0, 1.0), &uv));
  EXPECT_MATRIX_NEAR(uv, Vec2(cam.cx(), cam.cy()), 1e-12);
}

TEST(Camera, ScaledHalfD455IsConsistent) {
  const Camera full = D455();
  const Camera half = full.Scaled(0.5);
  EXPECT_EQ(half.width(), 424);
  EXPECT_EQ(half.height(), 240);
  EXPECT_EQ(half.model(), DistortionModel::kRadtan);
  EXPECT_DOUBLE_EQ(half.fx(), 0.5 * 416.85223429743274);
  EXPECT_DOUBLE_EQ(half.fy(), 0.5 * 414.92069080087543);
  EXPECT_DOUBLE_EQ(half.cx(), 0.5 * (421.02459311003213 + 0.5) - 0.5);
  EXPECT_DOUBLE_EQ(half.cy(), 0.5 * (237.76180565241077 + 0.5) - 0.5);
  EXPECT_EQ(half.distortion(), full.distortion());
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const Vec3 p(U(rng), 0.6 * U(rng), 1.0 + std::abs(U(rng)) * 4.0);
    Vec2 uv, uv_half;
    ASSERT_TRUE(full.Project(p, &uv));
    ASSERT_TRUE(half.Project(p, &uv_half));
    EXPECT_MATRIX_NEAR(uv_half, (0.5 * (uv.array() + 0.5) - 0.5).matrix(), 1e-9);
  }
  // The top-left corner of the image stays the top-left corner.
  Vec3 b_full, b_half;
  ASSERT_TRUE(full.Unproject(Vec2(-0.5, -0.5), &b_full));
  ASSERT_TRUE(half.Unproject(Vec2(-0.5, -0.5), &b_half));
  EXPECT_LT((b_full - b_half).norm(), 1e-9);

  const Camera resized = full.Resized(424, 240);
  EXPECT_EQ(resized.width(), 424);
  EXPECT_EQ(resized.height(), 240);
  EXPECT_MATRIX_NEAR(resized.params(), half.params(), 1e-12);
  EXPECT_MATRIX_NEAR(half.Scaled(2.0).params(), full.params(), 1e-12);
  EXPECT_EQ(half.Scaled(2.0).width(), 848);

  // Anisotropic resize: x and y scale separately.
  const Camera squashed = full.Resized(424, 480);
  Vec2 uv, uv_sq;
  ASSERT_TRUE(full.Project(Vec3(0.3, -0.2, 1.0), &uv));
  ASSERT_TRUE(squashed.Project(Vec3(0.3, -0.2, 1.0), &uv_sq));
  EXPECT_NEAR(uv_sq.x(), 0.5 * (uv.x() + 0.5) - 0.5, 1e-9);
  EXPECT_NEAR(uv_sq.y(), uv.y(), 1e-9);

  EXPECT_EQ(full.Scaled(0.0).width(), 0) << "an invalid scale gives an invalid camera";
  EXPECT_EQ(full.Scaled(-1.0).width(), 0);
  EXPECT_EQ(full.Resized(0, 240).width(), 0);
}

TEST(Camera, InImageUsesPixelCentreConvention) {
  const Camera cam = D455();
  EXPECT_TRUE(cam.InImage(Vec2(-0.5, -0.5)));
  EXPECT_TRUE(cam.InImage(Vec2(847.49, 479.49)));
  EXPECT_FALSE(cam.InImage(Vec2(847.5, 100)));
  EXPECT_FALSE(cam.InImage(Vec2(100, 479.5)));
  EXPECT_FALSE(cam.InImage(Vec2(-0.51, 100)));
  EXPECT_FALSE(cam.InImage(Vec2(100, std::numeric_limits<double>::quiet_NaN())));
  EXPECT_TRUE(cam.InImage(Vec2(10.0, 10.0), 10.0));
  EXPECT_FALSE(cam.InImage(Vec2(9.0, 10.0), 10.0));
  EXPECT_FALSE(cam.InImage(Vec2(838.0, 10.0), 10.0));
}

TEST(Camera, ToStringNamesModelAndIntrinsics) {
  const std::string s = D455().ToString();
  EXPECT_NE(s.find("848x480"), std::string::npos) << s;
  EXPECT_NE(s.find("radtan"), std::string::npos) << s;
  EXPECT_NE(s.find("416.852234"), std::string::npos) << s;
}

}  // namespace
}  // namespace nerfvins
