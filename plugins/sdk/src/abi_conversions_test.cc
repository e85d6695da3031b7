// The glue between the plugin C ABI and the SDK's C++ core
// (nerfvins/sdk/abi_conversions.h) and the entry-point helpers of
// nerfvins/plugin_helpers.hpp that build on it.
#include "nerfvins/sdk/abi_conversions.h"

#include <gtest/gtest.h>

#include <limits>
#include <thread>

namespace nerfvins {
namespace {

TEST(AbiConversions, CameraRoundTrip) {
  for (DistortionModel model :
       {DistortionModel::kNone, DistortionModel::kRadtan, DistortionModel::kEquidistant}) {
    const Vec4 d = model == DistortionModel::kNone ? Vec4::Zero() : Vec4(0.1, -0.02, 0.003, 0.0004);
    Result<Camera> created = Camera::Create(640, 480, 500.5, 501.25, 319.75, 240.5, model, d);
    ASSERT_TRUE(created.ok()) << created.status().ToString();
    const Camera cam = *created;
    const nv_camera c = ToNvCamera(cam);
    EXPECT_EQ(c.width, 640);
    EXPECT_EQ(c.height, 480);
    EXPECT_EQ(c.distortion_model, static_cast<int>(model));
    Result<Camera> back = FromNvCamera(c);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->params(), cam.params());
    EXPECT_EQ(back->model(), model);
  }
}

TEST(AbiConversions, InvalidCamerasAreRejectedWithTheFieldName) {
  const nv_camera ok =
      ToNvCamera(*Camera::Create(64, 48, 50, 50, 32, 24, DistortionModel::kNone, Vec4::Zero()));
  nv_camera c = ok;
  c.distortion_model = 5;
  Result<Camera> r = FromNvCamera(c, "render camera");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("render camera.distortion_model 5"), std::string::npos)
      << r.status().message();
  c = ok;
  c.fx = -1;
  EXPECT_FALSE(FromNvCamera(c).ok());
  c = ok;
  c.width = 0;
  EXPECT_FALSE(FromNvCamera(c).ok());
}

TEST(AbiConversions, PoseRoundTripAndValidation) {
  const SE3d T(ExpQuat(Vec3(0.3, -0.2, 0.9)), Vec3(1, -2, 3));
  const nv_pose p = ToNvPose(T);
  EXPECT_DOUBLE_EQ(p.qw, T.q().w());
  EXPECT_DOUBLE_EQ(p.tz, 3.0);
  Result<SE3d> back = FromNvPose(p);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(back->isApprox(T, 1e-12));
  nv_pose bad = p;
  bad.qw *= 1.1;
  EXPECT_FALSE(FromNvPose(bad).ok());
  bad = p;
  bad.tx = std::numeric_limits<double>::infinity();
  Result<SE3d> r = FromNvPose(bad, "T_map_rendered");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("T_map_rendered has a non-finite value"), std::string::npos);
}

TEST(AbiConversions, StatusCodes) {
  EXPECT_EQ(FromNvStatus(NV_OK), StatusCode::kOk);
  EXPECT_EQ(FromNvStatus(NV_ERR_CANCELLED), StatusCode::kCancelled);
  EXPECT_EQ(FromNvStatus(NV_ERR_NOT_FOUND), StatusCode::kNotFound);
  EXPECT_EQ(FromNvStatus(NV_ERR_DATA_LOSS), StatusCode::kDataLoss);
  EXPECT_EQ(FromNvStatus(99), StatusCode::kUnknown);
  EXPECT_EQ(FromNvStatus(-3), StatusCode::kUnknown);
}

TEST(AbiConversions, StatusCodesToNv) {
  // The codes nv_status has keep their number, both ways.
  for (StatusCode c : {StatusCode::kOk, StatusCode::kCancelled, StatusCode::kInvalidArgument,
                       StatusCode::kNotFound, StatusCode::kResourceExhausted,
                       StatusCode::kFailedPrecondition, StatusCode::kOutOfRange,
                       StatusCode::kUnimplemented, StatusCode::kInternal, StatusCode::kDataLoss}) {
    EXPECT_EQ(static_cast<int>(ToNvStatus(c)), static_cast<int>(c)) << StatusCodeName(c);
    EXPECT_EQ(FromNvStatus(ToNvStatus(c)), c) << StatusCodeName(c);
  }
  // The others are not in the ABI's enum: INTERNAL (the message keeps the rest).
  for (StatusCode c :
       {StatusCode::kUnknown, StatusCode::kDeadlineExceeded, StatusCode::kAlreadyExists,
        StatusCode::kPermissionDenied, StatusCode::kAborted, StatusCode::kUnavailable,
        StatusCode::kUnauthenticated})
    EXPECT_EQ(ToNvStatus(c), NV_ERR_INTERNAL) << StatusCodeName(c);
}

TEST(AbiConversions, ThrowIfErrorInsideTheGuardGivesTheCodeAndMessage) {
  sdk::ErrorStore store;
  EXPECT_EQ(sdk::Guard(store, [] { sdk::ThrowIfError(Status::Ok()); }), NV_OK);
  EXPECT_EQ(
      sdk::Guard(
          store,
          [] { sdk::ThrowIfError(DataLossError("/maps/a/model.nvnerf: truncated at byte 12")); }),
      NV_ERR_DATA_LOSS);
  EXPECT_STREQ(store.c_str(), "/maps/a/model.nvnerf: truncated at byte 12");
  EXPECT_EQ(sdk::Guard(store, [] { sdk::ThrowIfError(UnavailableError("busy")); }),
            NV_ERR_INTERNAL);
  EXPECT_STREQ(store.c_str(), "busy");
  // ValueOrThrow: the value, or the status as sdk::Error.
  int got = 0;
  EXPECT_EQ(sdk::Guard(store, [&] { got = sdk::ValueOrThrow(Result<int>(7)); }), NV_OK);
  EXPECT_EQ(got, 7);
  EXPECT_EQ(sdk::Guard(store, [&] { got = sdk::ValueOrThrow(Result<int>(NotFoundError("no x"))); }),
            NV_ERR_NOT_FOUND);
  EXPECT_STREQ(store.c_str(), "no x");
}

TEST(AbiConversions, CameraAndPoseArguments) {
  const Camera cam = *Camera::Create(64, 48, 50, 51, 31.5, 23.5, DistortionModel::kEquidistant,
                                     Vec4(0.1, 0.01, -0.001, 0.0001));
  const nv_camera c = ToNvCamera(cam);
  sdk::ErrorStore store;
  Camera back;
  EXPECT_EQ(sdk::Guard(store, [&] { back = sdk::CameraArg(&c, "camera"); }), NV_OK);
  EXPECT_EQ(back.params(), cam.params());
  EXPECT_EQ(back.model(), DistortionModel::kEquidistant);
  EXPECT_EQ(sdk::Guard(store, [&] { sdk::CameraArg(nullptr, "camera"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "camera is NULL");
  nv_camera bad = c;
  bad.fy = 0;
  EXPECT_EQ(sdk::Guard(store, [&] { sdk::CameraArg(&bad, "render camera"); }),
            NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(store.c_str()).find("render camera.fy must be finite and > 0"),
            std::string::npos)
      << store.c_str();

  const SE3d T(ExpQuat(Vec3(0.3, -0.2, 0.9)), Vec3(1, -2, 3));
  nv_pose p = ToNvPose(T);
  SE3d got;
  EXPECT_EQ(sdk::Guard(store, [&] { got = sdk::PoseArg(&p, "T_map_render"); }), NV_OK);
  EXPECT_TRUE(got.isApprox(T, 1e-15));
  // A quaternion off unit length by less than 1e-3 is normalized.
  p.qx *= 1.0004, p.qy *= 1.0004, p.qz *= 1.0004, p.qw *= 1.0004;
  EXPECT_EQ(sdk::Guard(store, [&] { got = sdk::PoseArg(&p, "T_map_render"); }), NV_OK);
  EXPECT_NEAR(got.q().norm(), 1.0, 1e-15);
  EXPECT_TRUE(got.isApprox(T, 1e-12));
  p.tz = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(sdk::Guard(store, [&] { sdk::PoseArg(&p, "T_map_render"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "T_map_render has a non-finite value");
}

const nv_renderer_vtable_v1 kNoRenderer{};
const nv_descriptor_vtable_v1 kNoDescriptor{};

TEST(PluginInfo, RendererAndDescriptorEntryPoints) {
  nv_plugin_v1 out{};
  out.struct_size = sizeof(out);
  ASSERT_EQ(sdk::FillPluginInfo(
                &out, sdk::RendererPluginInfo("checker", "1.2.3", "a floor", &kNoRenderer)),
            0);
  EXPECT_EQ(out.struct_size, sizeof(out));
  EXPECT_EQ(out.abi_major, static_cast<uint32_t>(NV_ABI_MAJOR));
  EXPECT_EQ(out.abi_minor, static_cast<uint32_t>(NV_ABI_MINOR));
  EXPECT_EQ(out.kind, NV_KIND_RENDERER);
  EXPECT_STREQ(out.name, "checker");
  EXPECT_STREQ(out.version, "1.2.3");
  EXPECT_STREQ(out.description, "a floor");
  EXPECT_EQ(out.renderer, &kNoRenderer);
  EXPECT_EQ(out.descriptor, nullptr);
  const nv_plugin_v1 d = sdk::DescriptorPluginInfo("patch", "0.1", "patches", &kNoDescriptor);
  EXPECT_EQ(d.kind, NV_KIND_DESCRIPTOR);
  EXPECT_EQ(d.renderer, nullptr);
  EXPECT_EQ(d.descriptor, &kNoDescriptor);
  EXPECT_STREQ(d.name, "patch");
}

TEST(PluginInfo, BuildMetricsAreThreadLocalAndStayUntilTheNextCall) {
  const char* a = nullptr;
  sdk::SetBuildMetrics("psnr: 27.5\n", &a);
  ASSERT_NE(a, nullptr);
  EXPECT_STREQ(a, "psnr: 27.5\n");
  const char* other = nullptr;
  std::thread([&] {
    const char* b = nullptr;
    sdk::SetBuildMetrics("psnr: 12\n", &b);
    EXPECT_STREQ(b, "psnr: 12\n");
    other = b;
  }).join();
  EXPECT_NE(other, a) << "each thread has its own buffer";
  EXPECT_STREQ(a, "psnr: 27.5\n");
  sdk::SetBuildMetrics("x: 1\n", nullptr);  // NULL out: nothing stored
  EXPECT_STREQ(a, "psnr: 27.5\n");
}

}  // namespace
}  // namespace nerfvins
