#include "nerfvins/sdk/abi_conversions.h"

#include <cmath>

namespace nerfvins {

nv_camera ToNvCamera(const Camera& camera) {
  nv_camera c{};
  c.width = camera.width();
  c.height = camera.height();
  c.fx = camera.fx();
  c.fy = camera.fy();
  c.cx = camera.cx();
  c.cy = camera.cy();
  switch (camera.model()) {
    case DistortionModel::kNone:
      c.distortion_model = NV_DISTORTION_NONE;
      break;
    case DistortionModel::kRadtan:
      c.distortion_model = NV_DISTORTION_RADTAN;
      break;
    case DistortionModel::kEquidistant:
      c.distortion_model = NV_DISTORTION_EQUIDISTANT;
      break;
  }
  const Vec4 d = camera.distortion();
  for (int i = 0; i < 4; ++i) c.distortion[i] = d[i];
  return c;
}

Result<Camera> FromNvCamera(const nv_camera& c, const std::string& what) {
  DistortionModel model;
  switch (c.distortion_model) {
    case NV_DISTORTION_NONE:
      model = DistortionModel::kNone;
      break;
    case NV_DISTORTION_RADTAN:
      model = DistortionModel::kRadtan;
      break;
    case NV_DISTORTION_EQUIDISTANT:
      model = DistortionModel::kEquidistant;
      break;
    default:
      return InvalidArgumentError(what + ".distortion_model " + std::to_string(c.distortion_model) +
                                  " is not 0 (none), 1 (radtan) or 2 (equidistant)");
  }
  Result<Camera> camera =
      Camera::Create(c.width, c.height, c.fx, c.fy, c.cx, c.cy, model,
                     Vec4(c.distortion[0], c.distortion[1], c.distortion[2], c.distortion[3]));
  if (!camera.ok()) return camera.status().WithContext(what);
  return camera;
}

nv_pose ToNvPose(const SE3d& T) {
  nv_pose p{};
  p.qx = T.q().x();
  p.qy = T.q().y();
  p.qz = T.q().z();
  p.qw = T.q().w();
  p.tx = T.p().x();
  p.ty = T.p().y();
  p.tz = T.p().z();
  return p;
}

Result<SE3d> FromNvPose(const nv_pose& p, const std::string& what) {
  const double v[7] = {p.qx, p.qy, p.qz, p.qw, p.tx, p.ty, p.tz};
  for (double x : v)
    if (!std::isfinite(x)) return InvalidArgumentError(what + " has a non-finite value");
  const double n = std::sqrt(p.qx * p.qx + p.qy * p.qy + p.qz * p.qz + p.qw * p.qw);
  if (std::abs(n - 1.0) > 1e-3)
    return InvalidArgumentError(what + " quaternion is not unit length (norm " + std::to_string(n) +
                                ")");
  return SE3d(QuatFromXYZW(p.qx, p.qy, p.qz, p.qw), Vec3(p.tx, p.ty, p.tz));
}

StatusCode FromNvStatus(int code) {
  if (code >= static_cast<int>(StatusCode::kOk) &&
      code <= static_cast<int>(StatusCode::kUnauthenticated))
    return static_cast<StatusCode>(code);
  return StatusCode::kUnknown;
}

nv_status ToNvStatus(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return NV_OK;
    case StatusCode::kCancelled:
      return NV_ERR_CANCELLED;
    case StatusCode::kInvalidArgument:
      return NV_ERR_INVALID_ARGUMENT;
    case StatusCode::kNotFound:
      return NV_ERR_NOT_FOUND;
    case StatusCode::kResourceExhausted:
      return NV_ERR_RESOURCE_EXHAUSTED;
    case StatusCode::kFailedPrecondition:
      return NV_ERR_FAILED_PRECONDITION;
    case StatusCode::kOutOfRange:
      return NV_ERR_OUT_OF_RANGE;
    case StatusCode::kUnimplemented:
      return NV_ERR_UNIMPLEMENTED;
    case StatusCode::kDataLoss:
      return NV_ERR_DATA_LOSS;
    default:
      return NV_ERR_INTERNAL;
  }
}

namespace sdk {

void ThrowIfError(const Status& status) {
  if (!status.ok()) Fail(ToNvStatus(status.code()), status.message());
}

Camera CameraArg(const nv_camera* camera, const char* what) {
  const nv_camera& c = CheckCamera(camera, what);
  Result<Camera> cam = FromNvCamera(c, what);
  if (!cam.ok()) Fail(NV_ERR_INVALID_ARGUMENT, cam.status().message());
  return *cam;
}

SE3d PoseArg(const nv_pose* pose, const char* what) {
  const nv_pose p = CheckPose(pose, what);
  return SE3d(QuatFromXYZW(p.qx, p.qy, p.qz, p.qw), Vec3(p.tx, p.ty, p.tz));
}

}  // namespace sdk
}  // namespace nerfvins
