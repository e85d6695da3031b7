// Conversions between the plugin C ABI value types (plugin_abi.h) and the
// project's C++ types. Used by the plugin host adapters; public so tools and
// tests that talk to the ABI directly convert the same way.
#pragma once

#include <opencv2/core.hpp>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins {

/// Camera -> nv_camera (same intrinsics, distortion model and size).
nv_camera ToNvCamera(const Camera& camera);
/// nv_camera -> Camera via Camera::Create (validated); errors name `what`.
Result<Camera> FromNvCamera(const nv_camera& camera, const std::string& what = "camera");

/// SE3d -> nv_pose (quaternion x, y, z, w + translation).
nv_pose ToNvPose(const SE3d& T);
/// nv_pose -> SE3d. Fails on non-finite values or a quaternion whose norm is
/// not within 1e-3 of 1 (it is normalized otherwise).
Result<SE3d> FromNvPose(const nv_pose& pose, const std::string& what = "pose");

/// A non-owning nv_image view of a CV_8UC1 (GRAY8) or CV_8UC3 (RGB8) image.
/// The view is valid while `image` is. Fails naming `what` for other types,
/// empty images or rows whose stride does not fit in int32.
Result<nv_image> ToNvImageView(const cv::Mat& image, const std::string& what = "image");

/// nv_status (same numbers as the gRPC codes) -> StatusCode; unknown values
/// map to kUnknown.
StatusCode FromNvStatus(int code);

}  // namespace nerfvins
