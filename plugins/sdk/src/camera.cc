#include "nerfvins/sdk/camera.h"

#include <Eigen/LU>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace nerfvins {

namespace {

// Below this normalized radius the equidistant model is evaluated by its
// Taylor series in r (see EquidistantRadial). The series is truncated after
// the r^4 term, so its error is O(r^6) ~ 1e-30 here; the closed form would
// divide by r and r^2 and lose all precision as r -> 0.
constexpr double kEquiSeriesRadius = 1e-5;

// Convergence threshold of UndistortToNormalized, in pixels (camera.h).
constexpr double kUndistortTolPx = 1e-10;
constexpr int kMaxNewtonIterations = 50;

std::string FormatDouble(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// theta_d(theta) = theta (1 + k1 th^2 + k2 th^4 + k3 th^6 + k4 th^8) and its
// derivative. Also the radtan radial profile r_d(r) = r (1 + k1 r^2 + k2 r^4)
// (k3 = k4 = 0 there), used for the initial guess of the undistortion.
struct OddPoly {
  double k1 = 0, k2 = 0, k3 = 0, k4 = 0;
  double Value(double t) const {
    const double t2 = t * t;
    return t * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
  }
  double Derivative(double t) const {
    const double t2 = t * t;
    return 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
  }
};

// Solves poly(t) = target for t in [0, t_max) on the first increasing branch
// of poly (poly(0) = 0, poly'(0) = 1). A bracket [lo, hi] with poly(lo) <
// target <= poly(hi) is grown from t = target while poly' stays positive, then
// refined by Newton steps safeguarded by bisection. Returns false when poly
// turns (poly' <= 0) or t reaches t_max before the target: the value is then
// outside the range of the model.
bool SolveOddPoly(const OddPoly& poly, double target, double t_max, double* t_out) {
  if (!std::isfinite(target) || target < 0.0) return false;
  if (target == 0.0) {
    *t_out = 0.0;
    return true;
  }
  double lo = 0.0;
  double hi = std::min(target, 0.5 * t_max);
  while (poly.Value(hi) < target) {
    if (poly.Derivative(hi) <= 0.0) return false;
    lo = hi;
    // Doubling, but never past t_max: the gap to t_max halves each step.
    hi = std::min(2.0 * hi, 0.5 * (hi + t_max));
    if (!(hi > lo)) return false;  // t_max reached within rounding
  }
  if (poly.Derivative(hi) <= 0.0) return false;
  double t = 0.5 * (lo + hi);
  for (int i = 0; i < 200; ++i) {
    const double f = poly.Value(t) - target;
    const double df = poly.Derivative(t);
    if (!(df > 0.0)) return false;
    if (f == 0.0) break;
    if (f < 0.0) {
      lo = t;
    } else {
      hi = t;
    }
    double t_next = t - f / df;
    if (!(t_next > lo && t_next < hi)) t_next = 0.5 * (lo + hi);
    const bool done = std::abs(t_next - t) <= 4e-16 * t;
    t = t_next;
    if (done || !(hi > lo)) break;
  }
  *t_out = t;
  return true;
}

// Equidistant radial factor s(r) = theta_d(atan r) / r of a normalized
// radius r, and g(r) = s'(r) / r (finite at r = 0 because s is even in r).
// With theta = atan(r) ~ r - r^3/3 + r^5/5 and theta_d as above:
//   s(r) = 1 + (k1 - 1/3) r^2 + (1/5 - k1 + k2) r^4 + O(r^6)
//   g(r) = 2 (k1 - 1/3) + 4 (1/5 - k1 + k2) r^2 + O(r^4)
// Also theta / r (needed by the parameter Jacobian) and theta^2.
struct EquiRadial {
  double s = 1.0;           // theta_d / r
  double g = 0.0;           // s'(r) / r
  double theta_over_r = 1;  // theta / r
  double theta2 = 0.0;      // theta^2
};

EquiRadial EquidistantRadial(double r, const Vec4& k) {
  EquiRadial out;
  const double r2 = r * r;
  if (r < kEquiSeriesRadius) {
    out.s = 1.0 + (k[0] - 1.0 / 3.0) * r2 + (0.2 - k[0] + k[1]) * r2 * r2;
    out.g = 2.0 * (k[0] - 1.0 / 3.0) + 4.0 * (0.2 - k[0] + k[1]) * r2;
    out.theta_over_r = 1.0 - r2 / 3.0 + 0.2 * r2 * r2;
    out.theta2 = r2 * out.theta_over_r * out.theta_over_r;
    return out;
  }
  const OddPoly poly{k[0], k[1], k[2], k[3]};
  const double theta = std::atan(r);
  const double theta_d = poly.Value(theta);
  const double dtheta_d_dr = poly.Derivative(theta) / (1.0 + r2);
  out.s = theta_d / r;
  out.g = (dtheta_d_dr - out.s) / r2;  // s'(r) = (theta_d'(r) r - theta_d) / r^2
  out.theta_over_r = theta / r;
  out.theta2 = theta * theta;
  return out;
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

const char* DistortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone:
      return "none";
    case DistortionModel::kRadtan:
      return "radtan";
    case DistortionModel::kEquidistant:
      return "equidistant";
  }
  return "unknown";
}

Result<DistortionModel> ParseDistortionModel(const std::string& name) {
  const std::string n = Lower(name);
  if (n == "radtan" || n == "radial-tangential") return DistortionModel::kRadtan;
  if (n == "equidistant" || n == "equi" || n == "fisheye") return DistortionModel::kEquidistant;
  if (n == "none" || n == "pinhole") return DistortionModel::kNone;
  return InvalidArgumentError("unknown distortion model '" + name +
                              "' (expected radtan | equidistant (equi, fisheye) | none (pinhole))");
}

Result<Camera> Camera::Create(int width, int height, double fx, double fy, double cx, double cy,
                              DistortionModel model, const Vec4& distortion) {
  auto bad = [](const std::string& field, const std::string& rule, const std::string& value) {
    return InvalidArgumentError("camera." + field + " must be " + rule + ", got " + value);
  };
  if (width <= 0) return bad("width", "> 0", std::to_string(width));
  if (height <= 0) return bad("height", "> 0", std::to_string(height));
  if (!std::isfinite(fx) || fx <= 0.0) return bad("fx", "finite and > 0", FormatDouble(fx));
  if (!std::isfinite(fy) || fy <= 0.0) return bad("fy", "finite and > 0", FormatDouble(fy));
  if (!std::isfinite(cx)) return bad("cx", "finite", FormatDouble(cx));
  if (!std::isfinite(cy)) return bad("cy", "finite", FormatDouble(cy));
  if (model != DistortionModel::kNone && model != DistortionModel::kRadtan &&
      model != DistortionModel::kEquidistant) {
    return bad("model", "none | radtan | equidistant", std::to_string(static_cast<int>(model)));
  }
  for (int i = 0; i < 4; ++i) {
    const std::string field = "distortion[" + std::to_string(i) + "]";
    if (!std::isfinite(distortion[i])) return bad(field, "finite", FormatDouble(distortion[i]));
    if (model == DistortionModel::kNone && distortion[i] != 0.0)
      return bad(field, "0 for distortion model none", FormatDouble(distortion[i]));
  }
  Camera cam;
  cam.width_ = width;
  cam.height_ = height;
  cam.model_ = model;
  cam.params_ << fx, fy, cx, cy, distortion;
  return cam;
}

Vec2 Camera::DistortNormalized(const Vec2& xy, Mat2* d_uv_d_xy, Mat28* d_uv_d_params) const {
  const double x = xy.x(), y = xy.y();
  const double fx = params_[0], fy = params_[1], cx = params_[2], cy = params_[3];
  Vec2 xd = xy;
  Mat2 d_xd_d_xy = Mat2::Identity();
  // d(xd, yd) / d(d0..d3).
  Eigen::Matrix<double, 2, 4> d_xd_d_dist = Eigen::Matrix<double, 2, 4>::Zero();

  switch (model_) {
    case DistortionModel::kNone:
      break;
    case DistortionModel::kRadtan: {
      const double k1 = params_[4], k2 = params_[5], p1 = params_[6], p2 = params_[7];
      const double r2 = x * x + y * y;
      const double radial = 1.0 + r2 * (k1 + k2 * r2);
      xd.x() = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
      xd.y() = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
      if (d_uv_d_xy) {
        const double d_radial_d_r2 = k1 + 2.0 * k2 * r2;
        const double dr_dx = 2.0 * x * d_radial_d_r2;  // d radial / dx
        const double dr_dy = 2.0 * y * d_radial_d_r2;
        d_xd_d_xy(0, 0) = radial + x * dr_dx + 2.0 * p1 * y + 6.0 * p2 * x;
        d_xd_d_xy(0, 1) = x * dr_dy + 2.0 * p1 * x + 2.0 * p2 * y;
        d_xd_d_xy(1, 0) = y * dr_dx + 2.0 * p1 * x + 2.0 * p2 * y;
        d_xd_d_xy(1, 1) = radial + y * dr_dy + 6.0 * p1 * y + 2.0 * p2 * x;
      }
      if (d_uv_d_params) {
        d_xd_d_dist << x * r2, x * r2 * r2, 2.0 * x * y, r2 + 2.0 * x * x,  //
            y * r2, y * r2 * r2, r2 + 2.0 * y * y, 2.0 * x * y;
      }
      break;
    }
    case DistortionModel::kEquidistant: {
      const double r = std::sqrt(x * x + y * y);
      const EquiRadial e = EquidistantRadial(r, params_.tail<4>());
      xd = e.s * xy;
      // d(s m)/dm = s I + m ds/dm^T, ds/dm = s'(r) m / r = g m.
      if (d_uv_d_xy) d_xd_d_xy = e.s * Mat2::Identity() + e.g * xy * xy.transpose();
      if (d_uv_d_params) {
        // d theta_d / d k_i = theta^(2i+1), so d xd / d k_i = (theta / r) theta^(2i) m.
        double pw = e.theta_over_r;
        for (int i = 0; i < 4; ++i) {
          pw *= e.theta2;
          d_xd_d_dist.col(i) = pw * xy;
        }
      }
      break;
    }
  }

  const Vec2 uv(fx * xd.x() + cx, fy * xd.y() + cy);
  if (d_uv_d_xy) {
    d_uv_d_xy->row(0) = fx * d_xd_d_xy.row(0);
    d_uv_d_xy->row(1) = fy * d_xd_d_xy.row(1);
  }
  if (d_uv_d_params) {
    d_uv_d_params->setZero();
    (*d_uv_d_params)(0, 0) = xd.x();
    (*d_uv_d_params)(1, 1) = xd.y();
    (*d_uv_d_params)(0, 2) = 1.0;
    (*d_uv_d_params)(1, 3) = 1.0;
    d_uv_d_params->block<1, 4>(0, 4) = fx * d_xd_d_dist.row(0);
    d_uv_d_params->block<1, 4>(1, 4) = fy * d_xd_d_dist.row(1);
  }
  return uv;
}

bool Camera::Project(const Vec3& p_cam, Vec2* uv, Mat23* d_uv_d_p, Mat28* d_uv_d_params,
                     double min_depth) const {
  const double Z = p_cam.z();
  if (!p_cam.allFinite() || !(Z > min_depth)) return false;
  const double inv_z = 1.0 / Z;
  const Vec2 xy(p_cam.x() * inv_z, p_cam.y() * inv_z);
  Mat2 d_uv_d_xy;
  const Vec2 px = DistortNormalized(xy, d_uv_d_p ? &d_uv_d_xy : nullptr, d_uv_d_params);
  if (!px.allFinite()) return false;
  if (d_uv_d_p) {
    Mat23 d_xy_d_p;
    d_xy_d_p << inv_z, 0.0, -xy.x() * inv_z,  //
        0.0, inv_z, -xy.y() * inv_z;
    *d_uv_d_p = d_uv_d_xy * d_xy_d_p;
  }
  *uv = px;
  return true;
}

bool Camera::UndistortToNormalized(const Vec2& uv, Vec2* xy) const {
  if (!uv.allFinite() || width_ <= 0) return false;
  const double fx = params_[0], fy = params_[1], cx = params_[2], cy = params_[3];
  const Vec2 md((uv.x() - cx) / fx, (uv.y() - cy) / fy);  // distorted normalized point
  if (model_ == DistortionModel::kNone) {
    *xy = md;
    return true;
  }

  // Initial guess: invert the radial part exactly along the ray of md.
  const double rd = md.norm();
  Vec2 m = md;
  if (rd > 0.0) {
    if (model_ == DistortionModel::kEquidistant) {
      // theta_d = |md|; theta in [0, pi/2) for a point in front of the camera.
      const OddPoly poly{params_[4], params_[5], params_[6], params_[7]};
      double theta = 0.0;
      if (!SolveOddPoly(poly, rd, 0.5 * M_PI, &theta)) return false;
      m = (std::tan(theta) / rd) * md;
    } else {
      // Radial part of radtan, r_d = r (1 + k1 r^2 + k2 r^4); tangential
      // terms are handled by the 2-D Newton iterations below.
      const OddPoly poly{params_[4], params_[5], 0.0, 0.0};
      double r = 0.0;
      if (SolveOddPoly(poly, rd, 1e6, &r)) m = (r / rd) * md;
    }
  }

  // Newton on the 2x2 Jacobian with a backtracking line search on the pixel
  // residual, which makes it robust where the distortion is strong.
  auto residual_px = [&](const Vec2& m_in, Vec2* e, Mat2* J) {
    const Vec2 u = DistortNormalized(m_in, J);
    *e = uv - u;
    return e->norm();
  };
  Vec2 e;
  Mat2 J;
  double err = residual_px(m, &e, &J);
  for (int it = 0; it < kMaxNewtonIterations && std::isfinite(err); ++it) {
    if (err < kUndistortTolPx) break;
    const double det = J.determinant();
    if (!(std::abs(det) > 0.0) || !std::isfinite(det)) return false;
    const Vec2 step = J.inverse() * e;
    double alpha = 1.0;
    bool improved = false;
    for (int ls = 0; ls < 30; ++ls, alpha *= 0.5) {
      const Vec2 m_try = m + alpha * step;
      Vec2 e_try;
      Mat2 J_try;
      const double err_try = residual_px(m_try, &e_try, &J_try);
      if (std::isfinite(err_try) && err_try < err) {
        m = m_try, e = e_try, J = J_try, err = err_try;
        improved = true;
        break;
      }
    }
    if (!improved) break;
  }
  if (!(err < kUndistortTolPx)) return false;
  // A solution where the distortion map folds over (det J <= 0) is not a
  // valid preimage: the model is only meaningful on its invertible region.
  if (!(J.determinant() > 0.0)) return false;
  *xy = m;
  return true;
}

bool Camera::Unproject(const Vec2& uv, Vec3* bearing) const {
  Vec2 xy;
  if (!UndistortToNormalized(uv, &xy)) return false;
  *bearing = Vec3(xy.x(), xy.y(), 1.0).normalized();
  return true;
}

bool Camera::InImage(const Vec2& uv, double border) const {
  // Pixel centres run from 0 to width-1; the image area is [-0.5, width-0.5).
  return uv.allFinite() && uv.x() >= -0.5 + border && uv.y() >= -0.5 + border &&
         uv.x() < width_ - 0.5 - border && uv.y() < height_ - 0.5 - border;
}

Camera Camera::Scaled(double scale) const {
  if (!std::isfinite(scale) || scale <= 0.0) return Camera();
  const int w = static_cast<int>(std::lround(scale * width_));
  const int h = static_cast<int>(std::lround(scale * height_));
  if (w <= 0 || h <= 0) return Camera();
  Camera c = *this;
  c.width_ = w;
  c.height_ = h;
  c.params_[0] = scale * params_[0];
  c.params_[1] = scale * params_[1];
  c.params_[2] = scale * (params_[2] + 0.5) - 0.5;
  c.params_[3] = scale * (params_[3] + 0.5) - 0.5;
  return c;
}

Camera Camera::Resized(int new_width, int new_height) const {
  if (new_width <= 0 || new_height <= 0 || width_ <= 0 || height_ <= 0) return Camera();
  const double sx = static_cast<double>(new_width) / width_;
  const double sy = static_cast<double>(new_height) / height_;
  Camera c = *this;
  c.width_ = new_width;
  c.height_ = new_height;
  c.params_[0] = sx * params_[0];
  c.params_[1] = sy * params_[1];
  c.params_[2] = sx * (params_[2] + 0.5) - 0.5;
  c.params_[3] = sy * (params_[3] + 0.5) - 0.5;
  return c;
}

std::string Camera::ToString() const {
  std::ostringstream os;
  os.precision(10);
  os << "Camera(" << width_ << "x" << height_ << ", pinhole-" << DistortionModelName(model_)
     << ", fx=" << params_[0] << ", fy=" << params_[1] << ", cx=" << params_[2]
     << ", cy=" << params_[3] << ", d=[" << params_[4] << ", " << params_[5] << ", " << params_[6]
     << ", " << params_[7] << "])";
  return os.str();
}

}  // namespace nerfvins
