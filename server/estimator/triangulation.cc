#include "server/estimator/triangulation.h"

#include <Eigen/QR>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <sstream>

namespace nerfvins::estimator {
namespace {

TriangulationResult Fail(TriangulationFailure f, const std::string& msg) {
  TriangulationResult r;
  r.failure = f;
  r.message = msg;
  return r;
}

std::string Num(double v) {
  std::ostringstream os;
  os.precision(4);
  os << v;
  return os.str();
}

}  // namespace

Status TriangulationOptions::Validate(const std::string& prefix) const {
  auto err = [&](const std::string& field, const std::string& rule, double v) {
    return InvalidArgumentError(prefix + "." + field + " must be " + rule + ", got " + Num(v));
  };
  // Upper bounds: session overrides come from clients (issue 17).
  if (!(min_depth > 0)) return err("min_depth", "> 0", min_depth);
  if (!(max_depth > min_depth && max_depth <= 1e6))
    return err("max_depth", "> min_depth and <= 1e6", max_depth);
  if (!(max_condition > 1 && max_condition <= 1e12))
    return err("max_condition", "in (1, 1e12]", max_condition);
  if (!(min_parallax_deg >= 0) || !(min_parallax_deg < 90))
    return err("min_parallax_deg", "in [0, 90)", min_parallax_deg);
  if (max_iterations < 0 || max_iterations > 100)
    return err("max_iterations", "in [0, 100]", max_iterations);
  if (!(max_rms_sigma > 0 && max_rms_sigma <= 1e6))
    return err("max_rms_sigma", "in (0, 1e6]", max_rms_sigma);
  return Status::Ok();
}

const char* TriangulationFailureName(TriangulationFailure f) {
  switch (f) {
    case TriangulationFailure::kNone:
      return "ok";
    case TriangulationFailure::kTooFewViews:
      return "too_few_views";
    case TriangulationFailure::kIllConditioned:
      return "ill_conditioned";
    case TriangulationFailure::kBehindCamera:
      return "behind_camera";
    case TriangulationFailure::kTooClose:
      return "too_close";
    case TriangulationFailure::kTooFar:
      return "too_far";
    case TriangulationFailure::kLowParallax:
      return "low_parallax";
    case TriangulationFailure::kLargeResidual:
      return "large_residual";
  }
  return "unknown";
}

TriangulationResult Triangulate(const std::vector<TriangulationView>& views,
                                const TriangulationOptions& o) {
  const int n = static_cast<int>(views.size());
  if (n < 2) {
    return Fail(TriangulationFailure::kTooFewViews,
                "need at least 2 views, got " + std::to_string(n));
  }
  // Relative poses T_i_a = T_cam_i_world * T_world_a.
  const SE3d T_world_a = views[0].T_world_cam;
  std::vector<Mat3> R_ia(n);
  std::vector<Vec3> t_ia(n);
  for (int i = 0; i < n; ++i) {
    const SE3d T_ia = views[i].T_world_cam.inverse() * T_world_a;
    R_ia[i] = T_ia.R();
    t_ia[i] = T_ia.p();
  }

  // 1. Linear DLT in the anchor frame.
  Eigen::MatrixXd A(2 * n, 3);
  Eigen::VectorXd b(2 * n);
  for (int i = 0; i < n; ++i) {
    const Vec2& z = views[i].z;
    const Mat3& R = R_ia[i];
    const Vec3& t = t_ia[i];
    A.row(2 * i) = z.x() * R.row(2) - R.row(0);
    A.row(2 * i + 1) = z.y() * R.row(2) - R.row(1);
    b[2 * i] = t.x() - z.x() * t.z();
    b[2 * i + 1] = t.y() - z.y() * t.z();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  const Vec3 sv = svd.singularValues();
  const double cond = sv[2] > 0 ? sv[0] / sv[2] : std::numeric_limits<double>::infinity();
  if (!(cond <= o.max_condition)) {
    auto r = Fail(TriangulationFailure::kIllConditioned,
                  "condition number " + Num(cond) + " above max_condition " + Num(o.max_condition));
    r.condition = cond;
    return r;
  }
  Vec3 p_a = A.colPivHouseholderQr().solve(b);
  if (!(p_a.z() > 0) || !p_a.allFinite()) {
    auto r = Fail(TriangulationFailure::kBehindCamera,
                  "linear solution has depth " + Num(p_a.z()) + " m in the first view");
    r.condition = cond;
    return r;
  }

  // 2. Gauss-Newton on f = (x/z, y/z, 1/z) in the anchor frame; the projection
  // in view i is pi(q_i), q_i = R_ia (alpha, beta, 1) + rho t_ia.
  Vec3 f(p_a.x() / p_a.z(), p_a.y() / p_a.z(), 1.0 / p_a.z());
  auto cost = [&](const Vec3& ff, Eigen::MatrixXd* J, Eigen::VectorXd* e) {
    double c = 0;
    if (J) J->resize(2 * n, 3);
    if (e) e->resize(2 * n);
    for (int i = 0; i < n; ++i) {
      const Vec3 q = R_ia[i] * Vec3(ff.x(), ff.y(), 1.0) + ff.z() * t_ia[i];
      if (!(q.z() > 1e-9)) return std::numeric_limits<double>::infinity();
      const Vec2 h(q.x() / q.z(), q.y() / q.z());
      const Vec2 ei = views[i].W * (views[i].z - h);
      c += ei.squaredNorm();
      if (e) e->segment<2>(2 * i) = ei;
      if (J) {
        Eigen::Matrix<double, 2, 3> dpi;
        dpi << 1.0 / q.z(), 0.0, -q.x() / (q.z() * q.z()), 0.0, 1.0 / q.z(),
            -q.y() / (q.z() * q.z());
        Mat3 dq;
        dq.col(0) = R_ia[i].col(0);
        dq.col(1) = R_ia[i].col(1);
        dq.col(2) = t_ia[i];
        J->middleRows<2>(2 * i) = views[i].W * dpi * dq;  // d h / d f (e = W(z - h))
      }
    }
    return c;
  };
  Eigen::MatrixXd J;
  Eigen::VectorXd e;
  double c = cost(f, &J, &e);
  int it = 0;
  for (; it < o.max_iterations && std::isfinite(c); ++it) {
    const Mat3 H = J.transpose() * J;
    const Vec3 g = J.transpose() * e;
    const Vec3 step = H.ldlt().solve(g);
    if (!step.allFinite()) break;
    double alpha = 1.0;
    bool improved = false;
    for (int k = 0; k < 8; ++k, alpha *= 0.5) {
      const Vec3 fn = f + alpha * step;
      const double cn = cost(fn, nullptr, nullptr);
      if (cn < c) {
        f = fn;
        improved = true;
        break;
      }
    }
    if (!improved) break;
    const double c_old = c;
    c = cost(f, &J, &e);
    if (alpha * step.norm() < 1e-12 * (1.0 + f.norm()) || c_old - c < 1e-14 * (1.0 + c_old)) {
      ++it;
      break;
    }
  }

  TriangulationResult r;
  r.condition = cond;
  r.iterations = it;
  if (!(f.z() > 0) || !f.allFinite()) {
    return Fail(TriangulationFailure::kBehindCamera,
                "refined inverse depth " + Num(f.z()) + " is not positive");
  }
  const Vec3 p_anchor = Vec3(f.x(), f.y(), 1.0) / f.z();
  r.p_world = T_world_a * p_anchor;
  r.rms_sigma = std::sqrt(c / (2.0 * n));

  // 3. Checks.
  for (int i = 0; i < n; ++i) {
    const double depth = (R_ia[i] * p_anchor + t_ia[i]).z();
    if (!(depth > 0)) {
      r.failure = TriangulationFailure::kBehindCamera;
      r.message = "point behind view " + std::to_string(i) + " (depth " + Num(depth) + " m)";
      return r;
    }
    if (depth < o.min_depth) {
      r.failure = TriangulationFailure::kTooClose;
      r.message = "depth " + Num(depth) + " m in view " + std::to_string(i) + " below min_depth " +
                  Num(o.min_depth);
      return r;
    }
    if (depth > o.max_depth) {
      r.failure = TriangulationFailure::kTooFar;
      r.message = "depth " + Num(depth) + " m in view " + std::to_string(i) + " above max_depth " +
                  Num(o.max_depth);
      return r;
    }
  }
  double max_angle = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3 di = (r.p_world - views[i].T_world_cam.p()).normalized();
    for (int j = i + 1; j < n; ++j) {
      const Vec3 dj = (r.p_world - views[j].T_world_cam.p()).normalized();
      max_angle = std::max(max_angle, std::atan2(di.cross(dj).norm(), di.dot(dj)));
    }
  }
  r.parallax_deg = max_angle * 180.0 / M_PI;
  if (r.parallax_deg < o.min_parallax_deg) {
    r.failure = TriangulationFailure::kLowParallax;
    r.message = "parallax " + Num(r.parallax_deg) + " deg below min_parallax_deg " +
                Num(o.min_parallax_deg);
    return r;
  }
  if (!(r.rms_sigma <= o.max_rms_sigma)) {
    r.failure = TriangulationFailure::kLargeResidual;
    r.message =
        "RMS residual " + Num(r.rms_sigma) + " sigma above max_rms_sigma " + Num(o.max_rms_sigma);
    return r;
  }
  return r;
}

}  // namespace nerfvins::estimator
