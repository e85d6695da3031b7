// Camera models: pinhole + radtan, pinhole + equidistant (fisheye).
//
// Pixel convention: (0, 0) is the centre of the top-left pixel; u to the
// right, v down. Camera axes as OpenCV: x right, y down, z forward.
//
// Projection of a point p_cam = (X, Y, Z), Z > 0:
//   normalized      m = (x, y) = (X/Z, Y/Z)
//   radtan          r2 = x^2 + y^2, radial = 1 + k1 r2 + k2 r2^2
//                   x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//                   y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//   equidistant     r = |m|, theta = atan(r),
//                   theta_d = theta (1 + k1 th^2 + k2 th^4 + k3 th^6 + k4 th^8)
//                   (x_d, y_d) = (theta_d / r) m
//   pixel           u = fx x_d + cx,  v = fy y_d + cy
//
// The intrinsic parameter vector is ordered [fx, fy, cx, cy, d0, d1, d2, d3]
// where d = (k1, k2, p1, p2) for radtan and (k1, k2, k3, k4) for equidistant.
#pragma once

#include <Eigen/Core>
#include <string>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins {

enum class DistortionModel { kNone = 0, kRadtan = 1, kEquidistant = 2 };

/// "none" | "radtan" | "equidistant" (Kalibr spells the latter "equidistant").
const char* DistortionModelName(DistortionModel model);
/// Case-insensitive: "radtan" (also "radial-tangential", EuRoC sensor.yaml),
/// "equidistant" | "equi" | "fisheye", "none" | "pinhole". InvalidArgument
/// naming the text otherwise.
Result<DistortionModel> ParseDistortionModel(const std::string& name);

using Vec8 = Eigen::Matrix<double, 8, 1>;
using Mat23 = Eigen::Matrix<double, 2, 3>;
using Mat28 = Eigen::Matrix<double, 2, 8>;

class Camera {
 public:
  Camera() = default;

  /// Validated construction: positive size and focal lengths, finite values
  /// (model kNone also requires zero distortion). Errors name the field and
  /// value: "camera.fx must be finite and > 0, got -3".
  static Result<Camera> Create(int width, int height, double fx, double fy, double cx, double cy,
                               DistortionModel model, const Vec4& distortion);

  int width() const { return width_; }
  int height() const { return height_; }
  double fx() const { return params_[0]; }
  double fy() const { return params_[1]; }
  double cx() const { return params_[2]; }
  double cy() const { return params_[3]; }
  DistortionModel model() const { return model_; }
  Vec4 distortion() const { return params_.tail<4>(); }
  /// [fx, fy, cx, cy, d0..d3].
  const Vec8& params() const { return params_; }
  void set_params(const Vec8& params) { params_ = params; }

  /// Projects p_cam to pixels. Returns false (and leaves outputs untouched)
  /// if Z <= min_depth. Jacobians are optional out-parameters.
  bool Project(const Vec3& p_cam, Vec2* uv, Mat23* d_uv_d_p = nullptr,
               Mat28* d_uv_d_params = nullptr, double min_depth = 1e-6) const;

  /// Distorts a normalized image point (x, y) to pixels.
  Vec2 DistortNormalized(const Vec2& xy, Mat2* d_uv_d_xy = nullptr,
                         Mat28* d_uv_d_params = nullptr) const;

  /// Inverse of DistortNormalized by Gauss-Newton (iterative undistortion).
  /// Returns false if it did not converge to 1e-10 px.
  /// The initial guess inverts the radial profile exactly (1-D safeguarded
  /// Newton); then Newton on the 2x2 Jacobian with a backtracking line search.
  /// Also false where no preimage in front of the camera exists: equidistant
  /// pixels whose ray is >= 90 deg off the axis, and radtan pixels beyond the
  /// fold of the distortion polynomial (solutions with det(d_uv_d_xy) <= 0
  /// are rejected).
  bool UndistortToNormalized(const Vec2& uv, Vec2* xy) const;

  /// Unit bearing vector in the camera frame for a pixel (false on failure).
  /// Succeeds exactly where UndistortToNormalized does, so the bearing always
  /// has z > 0 and Project(bearing) reproduces the pixel.
  bool Unproject(const Vec2& uv, Vec3* bearing) const;

  /// Whether a pixel lies inside the image with `border` pixels of margin.
  bool InImage(const Vec2& uv, double border = 0.0) const;

  /// The same camera at a different resolution: pixel-centre convention, so
  /// u' = s (u + 0.5) - 0.5. Distortion coefficients are unchanged.
  /// The size is rounded (round(s w) x round(s h)); the intrinsics use s
  /// exactly. A non-positive or non-finite scale gives Camera() (0x0).
  Camera Scaled(double scale) const;
  /// Scaled to an exact target size (separate x / y factors
  /// s_x = new_width / width, s_y = new_height / height). Non-positive sizes
  /// give Camera() (0x0).
  Camera Resized(int new_width, int new_height) const;

  std::string ToString() const;

 private:
  int width_ = 0;
  int height_ = 0;
  DistortionModel model_ = DistortionModel::kNone;
  Vec8 params_ = Vec8::Zero();
};

}  // namespace nerfvins
