#include "server/service/conversions.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace nerfvins::service {
namespace {

namespace pb = ::nerfvins::v1;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

CameraCalibration MakeCalib(DistortionModel model) {
  CameraCalibration c;
  Vec4 d = model == DistortionModel::kNone ? Vec4::Zero() : Vec4(0.1, -0.02, 0.001, 0.002);
  c.camera = *Camera::Create(424, 240, 210.5, 211.0, 211.2, 119.8, model, d);
  c.T_imu_cam = SE3d(ExpQuat(Vec3(0.1, -0.2, 0.3)), Vec3(0.01, 0.02, -0.03));
  c.time_offset_s = 0.0042;
  return c;
}

TEST(Conversions, CalibrationRoundTrip) {
  for (DistortionModel m :
       {DistortionModel::kNone, DistortionModel::kRadtan, DistortionModel::kEquidistant}) {
    const CameraCalibration c = MakeCalib(m);
    pb::CameraCalibration p;
    ToProto(c, &p);
    Result<CameraCalibration> back = FromProto(p, "cal");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->camera.model(), m);
    EXPECT_EQ(back->camera.width(), 424);
    EXPECT_EQ(back->camera.params(), c.camera.params());
    EXPECT_TRUE(back->T_imu_cam.isApprox(c.T_imu_cam, 1e-15));
    EXPECT_EQ(back->time_offset_s, c.time_offset_s);
  }
}

TEST(Conversions, CalibrationErrorsNameTheField) {
  pb::CameraCalibration p;
  ToProto(MakeCalib(DistortionModel::kRadtan), &p);
  auto expect = [](const pb::CameraCalibration& q, const std::string& needle) {
    Result<CameraCalibration> r = FromProto(q, "open.calibration.camera");
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.status().message().find(needle), std::string::npos) << r.status().message();
  };
  pb::CameraCalibration q = p;
  q.set_fx(kNaN);
  expect(q, "open.calibration.camera");
  q = p;
  q.set_model(pb::CameraCalibration::MODEL_UNSPECIFIED);
  expect(q, "open.calibration.camera.model");
  q = p;
  q.clear_distortion();
  expect(q, "open.calibration.camera.distortion");
  q = p;
  q.set_distortion(2, std::numeric_limits<double>::infinity());
  expect(q, "open.calibration.camera.distortion[2]");
  q = p;
  q.set_width(0);
  expect(q, "width/height");
  q = p;
  q.clear_t_imu_cam();
  expect(q, "open.calibration.camera.T_imu_cam.orientation");
  q = p;
  q.mutable_t_imu_cam()->mutable_position()->set_y(kNaN);
  expect(q, "open.calibration.camera.T_imu_cam.position.y");
  q = p;
  q.set_time_offset_s(kNaN);
  expect(q, "time_offset_s");
}

TEST(Conversions, PosesAndQuaternions) {
  const SE3d T(ExpQuat(Vec3(0.3, 0.2, -0.1)), Vec3(1, 2, 3));
  pb::Pose p;
  ToProto(T, &p);
  EXPECT_EQ(p.orientation().w(), T.q().w());
  Result<SE3d> back = FromProto(p, "pose");
  ASSERT_TRUE(back.ok());
  // Bit-exact round trip (no renormalization of a unit quaternion).
  EXPECT_EQ(back->q().coeffs(), T.q().coeffs());
  EXPECT_EQ(back->p(), T.p());
  for (int i = 0; i < 1000; ++i) {
    const SE3d Ti(ExpQuat(Vec3(0.001 * i, -0.002 * i, 0.3 + 0.0007 * i)), Vec3(i, 0, 0));
    pb::Pose pi;
    ToProto(Ti, &pi);
    ASSERT_EQ(FromProto(pi, "pose")->q().coeffs(), Ti.q().coeffs()) << i;
  }
  // A quaternion 5e-4 off unit norm is normalized; 1e-2 off is refused.
  p.mutable_orientation()->set_w(p.orientation().w() * (1 + 5e-4));
  EXPECT_TRUE(FromProto(p, "pose").ok());
  p.mutable_orientation()->set_w(p.orientation().w() * 1.05);
  Result<SE3d> bad = FromProto(p, "pose");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("pose.orientation"), std::string::npos);
  Result<Quat> unset = FromProto(pb::Quaternion(), "q");
  ASSERT_FALSE(unset.ok());
  EXPECT_NE(unset.status().message().find("unset"), std::string::npos);
}

TEST(Conversions, Sim3ScaleZeroMeansOne) {
  pb::Sim3 s;
  ToProto(SE3d(Quat::Identity(), Vec3(1, 0, 0)), s.mutable_pose());
  Result<Sim3d> r = FromProto(s, "T_map_world");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->scale(), 1.0);
  s.set_scale(-2);
  EXPECT_FALSE(FromProto(s, "T_map_world").ok());
  s.set_scale(2.5);
  EXPECT_EQ(FromProto(s, "T_map_world")->scale(), 2.5);
}

TEST(Conversions, ImuNoiseAndSamples) {
  pb::ImuNoise n;
  ImuNoise noise{1e-4, 1e-5, 1e-3, 1e-4, 400};
  ToProto(noise, &n);
  ASSERT_TRUE(FromProto(n, "imu").ok());
  n.set_rate_hz(0);
  Result<ImuNoise> bad = FromProto(n, "open.calibration.imu");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("open.calibration.imu.rate_hz"), std::string::npos);

  ImuSample s;
  s.t_ns = 42;
  s.gyro = Vec3(0.1, 0.2, 0.3);
  s.accel = Vec3(0, 0, 9.81);
  pb::ImuSample ps;
  ToProto(s, &ps);
  Result<ImuSample> back = FromProto(ps, "imu.samples[0]");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->t_ns, 42);
  EXPECT_EQ(back->gyro, s.gyro);
  ps.mutable_accel()->set_z(kNaN);
  Result<ImuSample> nan = FromProto(ps, "imu.samples[0]");
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("imu.samples[0].accel.z must be finite"), std::string::npos)
      << nan.status().message();
}

TEST(Conversions, CovarianceRowMajor) {
  Mat6 P;
  for (int i = 0; i < 36; ++i) P(i / 6, i % 6) = i;
  pb::PoseEstimate e;
  CovarianceToProto(P, e.mutable_covariance());
  ASSERT_EQ(e.covariance_size(), 36);
  EXPECT_EQ(e.covariance(7), 7.0);  // row 1, col 1
  Result<Mat6> back = CovarianceFromProto(e.covariance(), "cov");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, P);
}

TEST(Conversions, InitialState) {
  InitialStateValue v;
  v.t_ns = 5;
  v.T_world_imu = SE3d(ExpQuat(Vec3(0, 0, 1)), Vec3(1, 2, 3));
  v.v_world_imu = Vec3(0.1, 0, 0);
  v.sigmas.assign(15, 0.01);
  pb::InitialState p;
  ToProto(v, &p);
  Result<InitialStateValue> back = FromProto(p, "open.initial_state");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->sigmas.size(), 15u);
  EXPECT_TRUE(back->T_world_imu.isApprox(v.T_world_imu, 1e-15));
  p.add_sigmas(1);
  EXPECT_FALSE(FromProto(p, "open.initial_state").ok());
  p.mutable_sigmas()->RemoveLast();
  p.set_sigmas(3, 0);
  Result<InitialStateValue> zero = FromProto(p, "open.initial_state");
  ASSERT_FALSE(zero.ok());
  EXPECT_NE(zero.status().message().find("open.initial_state.sigmas[3]"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins::service
