// Glue between the plugin C ABI (nerfvins/plugin_abi.h) and the SDK's C++
// core, in one place for both sides of the boundary:
//
//   * value types: nv_camera <-> Camera, nv_pose <-> SE3d (the plugins and the
//     host, server/plugin_host, convert the same way);
//   * status codes: StatusCode <-> nv_status;
//   * plugin side (namespace nerfvins::sdk, inside sdk::Guard / sdk::Call):
//     ThrowIfError / ValueOrThrow turn a Status into the sdk::Error that the
//     guard returns as nv_status + message, and CameraArg / PoseArg validate
//     and convert a vtable argument in one step.
#pragma once

#include <string>
#include <utility>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins {

/// Camera -> nv_camera (same intrinsics, distortion model and size).
nv_camera ToNvCamera(const Camera& camera);
/// nv_camera -> Camera via Camera::Create (validated); errors name `what`
/// ("camera.distortion_model 7 is not 0 (none), 1 (radtan) or 2 (equidistant)").
Result<Camera> FromNvCamera(const nv_camera& camera, const std::string& what = "camera");

/// SE3d -> nv_pose (quaternion x, y, z, w as stored + translation).
nv_pose ToNvPose(const SE3d& T);
/// nv_pose -> SE3d. Fails on non-finite values or a quaternion whose norm is
/// not within 1e-3 of 1 (it is normalized otherwise).
Result<SE3d> FromNvPose(const nv_pose& pose, const std::string& what = "pose");

/// nv_status (same numbers as the gRPC codes) -> StatusCode; values outside
/// the gRPC range map to kUnknown.
StatusCode FromNvStatus(int code);
/// StatusCode -> nv_status: the codes nv_status has keep their number, the
/// others (UNKNOWN, DEADLINE_EXCEEDED, ALREADY_EXISTS, PERMISSION_DENIED,
/// ABORTED, UNAVAILABLE, UNAUTHENTICATED) become NV_ERR_INTERNAL.
nv_status ToNvStatus(StatusCode code);

namespace sdk {

/// Throws sdk::Error(ToNvStatus(code), message) for a non-OK status (for use
/// inside sdk::Guard, sdk::Call, sdk::Create, sdk::CallStatic).
void ThrowIfError(const Status& status);

/// The value of `result`, or throws its status (ThrowIfError).
template <typename T>
T ValueOrThrow(Result<T> result) {
  if (!result.ok()) ThrowIfError(result.status());
  return std::move(result).value();
}

/// A renderer's camera argument: CheckCamera (NULL, sizes, finite values,
/// model) then FromNvCamera; INVALID_ARGUMENT naming `what` otherwise.
Camera CameraArg(const nv_camera* camera, const char* what = "camera");

/// A pose argument: CheckPose (NULL, finite, unit quaternion within 1e-3) then
/// SE3d with the normalized quaternion; INVALID_ARGUMENT naming `what`.
SE3d PoseArg(const nv_pose* pose, const char* what = "pose");

}  // namespace sdk
}  // namespace nerfvins
