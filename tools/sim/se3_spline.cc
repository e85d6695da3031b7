#include "tools/sim/se3_spline.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

namespace nerfvins::sim {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// Cumulative basis lambda_1..3 of the uniform cubic B-spline and its first
// and second derivatives with respect to u.
struct CumulativeBasis {
  double l[3];
  double dl[3];
  double ddl[3];
};

CumulativeBasis Basis(double u) {
  const double u2 = u * u;
  const double u3 = u2 * u;
  CumulativeBasis b;
  b.l[0] = (5.0 + 3.0 * u - 3.0 * u2 + u3) / 6.0;
  b.l[1] = (1.0 + 3.0 * u + 3.0 * u2 - 2.0 * u3) / 6.0;
  b.l[2] = u3 / 6.0;
  b.dl[0] = (3.0 - 6.0 * u + 3.0 * u2) / 6.0;
  b.dl[1] = (3.0 + 6.0 * u - 6.0 * u2) / 6.0;
  b.dl[2] = 0.5 * u2;
  b.ddl[0] = u - 1.0;
  b.ddl[1] = 1.0 - 2.0 * u;
  b.ddl[2] = u;
  return b;
}

// Non-cumulative basis b_0..b_3 (the weights of control points s..s+3).
void PlainBasis(double u, double w[4]) {
  const CumulativeBasis c = Basis(u);
  w[0] = 1.0 - c.l[0];
  w[1] = c.l[0] - c.l[1];
  w[2] = c.l[1] - c.l[2];
  w[3] = c.l[2];
}

// R_s * prod Exp(lambda_j d_j) for explicit control rotations.
Quat CumulativeRotation(const Quat& r0, const Quat& r1, const Quat& r2, const Quat& r3, double u) {
  const CumulativeBasis b = Basis(u);
  const Vec3 d1 = LogQuat(r0.conjugate() * r1);
  const Vec3 d2 = LogQuat(r1.conjugate() * r2);
  const Vec3 d3 = LogQuat(r2.conjugate() * r3);
  return (r0 * ExpQuat(b.l[0] * d1) * ExpQuat(b.l[1] * d2) * ExpQuat(b.l[2] * d3)).normalized();
}

// Slerp/lerp interpolation of a sorted pose list at time t (clamped).
SE3d InterpolatePoses(const std::vector<StampedPose>& poses, double t) {
  if (t <= poses.front().t_s) return poses.front().T_world_body;
  if (t >= poses.back().t_s) return poses.back().T_world_body;
  const auto it = std::upper_bound(poses.begin(), poses.end(), t,
                                   [](double tt, const StampedPose& p) { return tt < p.t_s; });
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  const double alpha = (t - a.t_s) / (b.t_s - a.t_s);
  return Interpolate(a.T_world_body, b.T_world_body, alpha);
}

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

}  // namespace

Status SplineFitOptions::Validate() const {
  if (!(knot_spacing_s > 0.0 && knot_spacing_s <= 1.0))
    return InvalidArgumentError("spline.knot_spacing_s must be in (0, 1] s, got " +
                                Num(knot_spacing_s));
  if (max_iterations < 1)
    return InvalidArgumentError("spline.max_iterations must be >= 1, got " +
                                std::to_string(max_iterations));
  if (!(function_tolerance > 0.0))
    return InvalidArgumentError("spline.function_tolerance must be > 0, got " +
                                Num(function_tolerance));
  return Status::Ok();
}

Result<SE3Spline> SE3Spline::Create(double t0_s, double dt_s, std::vector<Quat> rotations,
                                    std::vector<Vec3> positions, double t_min_s, double t_max_s) {
  if (!std::isfinite(t0_s)) return InvalidArgumentError("spline: t0 must be finite");
  if (!(dt_s > 0.0) || !std::isfinite(dt_s))
    return InvalidArgumentError("spline: knot spacing must be > 0, got " + Num(dt_s));
  if (rotations.size() < 4)
    return InvalidArgumentError("spline: needs >= 4 control points, got " +
                                std::to_string(rotations.size()));
  if (rotations.size() != positions.size())
    return InvalidArgumentError("spline: " + std::to_string(rotations.size()) +
                                " control rotations but " + std::to_string(positions.size()) +
                                " control positions");
  for (size_t k = 0; k < rotations.size(); ++k) {
    const double n = rotations[k].norm();
    if (!std::isfinite(n) || n < 1e-6 || !positions[k].allFinite())
      return InvalidArgumentError("spline: control point " + std::to_string(k) +
                                  " is not finite / not a rotation");
    rotations[k].normalize();
  }
  SE3Spline s;
  s.t0_ = t0_s;
  s.dt_ = dt_s;
  const double t_end = t0_s + static_cast<double>(rotations.size() - 3) * dt_s;
  s.t_min_ = std::max(t0_s, t_min_s);
  s.t_max_ = std::min(t_end, t_max_s);
  if (!(s.t_min_ < s.t_max_))
    return InvalidArgumentError("spline: empty valid range [" + Num(s.t_min_) + ", " +
                                Num(s.t_max_) + "]");
  s.rotations_ = std::move(rotations);
  s.positions_ = std::move(positions);
  return s;
}

void SE3Spline::Locate(double t_s, int* segment, double* u) const {
  const double x = (t_s - t0_) / dt_;
  const int last = static_cast<int>(rotations_.size()) - 4;
  int s = static_cast<int>(std::floor(x));
  s = std::clamp(s, 0, last);
  *segment = s;
  *u = std::clamp(x - s, 0.0, 1.0);
}

Quat SE3Spline::RotationAt(int s, double u) const {
  return CumulativeRotation(rotations_[s], rotations_[s + 1], rotations_[s + 2], rotations_[s + 3],
                            u);
}

Vec3 SE3Spline::PositionAt(int s, double u) const {
  double w[4];
  PlainBasis(u, w);
  return w[0] * positions_[s] + w[1] * positions_[s + 1] + w[2] * positions_[s + 2] +
         w[3] * positions_[s + 3];
}

Result<SE3d> SE3Spline::Pose(double t_s) const {
  if (!InRange(t_s))
    return OutOfRangeError("spline: t = " + Num(t_s) + " s outside the valid range [" +
                           Num(t_min_) + ", " + Num(t_max_) + "]");
  int s = 0;
  double u = 0.0;
  Locate(t_s, &s, &u);
  return SE3d(RotationAt(s, u), PositionAt(s, u));
}

Result<SplineState> SE3Spline::Evaluate(double t_s) const {
  if (!InRange(t_s))
    return OutOfRangeError("spline: t = " + Num(t_s) + " s outside the valid range [" +
                           Num(t_min_) + ", " + Num(t_max_) + "]");
  int s = 0;
  double u = 0.0;
  Locate(t_s, &s, &u);
  const CumulativeBasis b = Basis(u);
  const double inv_dt = 1.0 / dt_;
  const double inv_dt2 = inv_dt * inv_dt;

  // Rotation and its derivatives (the recursion in se3_spline.h).
  Quat R = rotations_[s];
  Vec3 omega = Vec3::Zero();
  Vec3 alpha = Vec3::Zero();
  for (int j = 0; j < 3; ++j) {
    const Vec3 d = LogQuat(rotations_[s + j].conjugate() * rotations_[s + j + 1]);
    const Quat A = ExpQuat(b.l[j] * d);
    const Mat3 At = A.conjugate().toRotationMatrix();
    const Vec3 w_dot_term = b.dl[j] * inv_dt * d;
    const Vec3 rotated_omega = At * omega;
    alpha = At * alpha + rotated_omega.cross(w_dot_term) + b.ddl[j] * inv_dt2 * d;
    omega = rotated_omega + w_dot_term;
    R = R * A;
  }
  R.normalize();

  // Position and its derivatives (cumulative form, linear in the points).
  Vec3 p = positions_[s];
  Vec3 v = Vec3::Zero();
  Vec3 a = Vec3::Zero();
  for (int j = 0; j < 3; ++j) {
    const Vec3 dp = positions_[s + j + 1] - positions_[s + j];
    p += b.l[j] * dp;
    v += b.dl[j] * inv_dt * dp;
    a += b.ddl[j] * inv_dt2 * dp;
  }

  SplineState st;
  st.t_s = t_s;
  st.T_world_body = SE3d(R, p);
  st.omega_body = omega;
  st.alpha_body = alpha;
  st.v_world = v;
  st.a_world = a;
  st.specific_force_body = R.conjugate() * (a - GravityWorld());
  return st;
}

SplineFitReport SE3Spline::Residuals(const std::vector<StampedPose>& poses) const {
  SplineFitReport r;
  r.num_control_points = num_control_points();
  r.knot_spacing_s = dt_;
  double sp = 0.0;
  double sr = 0.0;
  for (const StampedPose& pose : poses) {
    auto T = Pose(pose.t_s);
    if (!T.ok()) continue;
    const double ep = (T->p() - pose.T_world_body.p()).norm();
    const double er = AngularDistance(T->q(), pose.T_world_body.q()) * kRadToDeg;
    sp += ep * ep;
    sr += er * er;
    r.max_position_m = std::max(r.max_position_m, ep);
    r.max_rotation_deg = std::max(r.max_rotation_deg, er);
    ++r.num_poses;
  }
  if (r.num_poses > 0) {
    r.rms_position_m = std::sqrt(sp / r.num_poses);
    r.rms_rotation_deg = std::sqrt(sr / r.num_poses);
  }
  return r;
}

Result<SE3Spline> SE3Spline::Fit(const std::vector<StampedPose>& poses,
                                 const SplineFitOptions& options, SplineFitReport* report) {
  NV_RETURN_IF_ERROR(options.Validate());
  const int M = static_cast<int>(poses.size());
  if (M < 4) return InvalidArgumentError("spline fit: needs >= 4 poses, got " + std::to_string(M));
  for (int i = 0; i < M; ++i) {
    const StampedPose& p = poses[i];
    if (!std::isfinite(p.t_s) || !p.T_world_body.p().allFinite() ||
        !p.T_world_body.q().coeffs().allFinite())
      return InvalidArgumentError("spline fit: pose " + std::to_string(i) + " is not finite");
    if (i > 0 && !(p.t_s > poses[i - 1].t_s))
      return InvalidArgumentError("spline fit: pose times must strictly increase; pose " +
                                  std::to_string(i) + " at t = " + Num(p.t_s) +
                                  " s follows t = " + Num(poses[i - 1].t_s) + " s");
  }
  const double t_first = poses.front().t_s;
  const double t_last = poses.back().t_s;
  const double span = t_last - t_first;
  const int num_segments =
      std::max(1, static_cast<int>(std::lround(span / options.knot_spacing_s)));
  const double dt = span / num_segments;
  const int N = num_segments + 3;
  if (M < N)
    return InvalidArgumentError("spline fit: " + std::to_string(M) + " poses over " + Num(span) +
                                " s cannot determine " + std::to_string(N) +
                                " control points at knot spacing " + Num(dt) +
                                " s; use a larger spline knot spacing");

  // Segment and u of every pose.
  std::vector<int> seg(M);
  std::vector<double> us(M);
  for (int i = 0; i < M; ++i) {
    const double x = (poses[i].t_s - t_first) / dt;
    const int s = std::clamp(static_cast<int>(std::floor(x)), 0, N - 4);
    seg[i] = s;
    us[i] = std::clamp(x - s, 0.0, 1.0);
  }

  // ---- Positions: linear least squares  min |A P - Y|^2 --------------------
  std::vector<Vec3> positions(N, Vec3::Zero());
  {
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(static_cast<size_t>(M) * 16 + N);
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(N, 3);
    for (int i = 0; i < M; ++i) {
      double w[4];
      PlainBasis(us[i], w);
      for (int a = 0; a < 4; ++a) {
        for (int c = 0; c < 4; ++c) trip.emplace_back(seg[i] + a, seg[i] + c, w[a] * w[c]);
        rhs.row(seg[i] + a) += w[a] * poses[i].T_world_body.p().transpose();
      }
    }
    // A tiny ridge keeps the normal equations positive definite without
    // measurably biasing the fit (the smallest diagonal entry is ~1e-2).
    for (int k = 0; k < N; ++k) trip.emplace_back(k, k, 1e-12);
    Eigen::SparseMatrix<double> H(N, N);
    H.setFromTriplets(trip.begin(), trip.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(H);
    if (ldlt.info() != Eigen::Success)
      return InternalError("spline fit: position normal equations are singular");
    const Eigen::MatrixXd sol = ldlt.solve(rhs);
    for (int k = 0; k < N; ++k) positions[k] = sol.row(k).transpose();
  }

  // ---- Rotations: Levenberg-Marquardt ---------------------------------------
  // Control point k sits (for smooth motion) at the pose at t_first + (k-1) dt.
  std::vector<Quat> rot(N);
  for (int k = 0; k < N; ++k) {
    rot[k] = InterpolatePoses(poses, t_first + (k - 1) * dt).q();
    if (k > 0 && rot[k].dot(rot[k - 1]) < 0.0) rot[k].coeffs() = -rot[k].coeffs();
  }
  std::vector<Quat> meas_conj(M);
  for (int i = 0; i < M; ++i) meas_conj[i] = poses[i].T_world_body.q().conjugate();

  auto residual = [&](int i, const Quat& r0, const Quat& r1, const Quat& r2, const Quat& r3) {
    return LogQuat(meas_conj[i] * CumulativeRotation(r0, r1, r2, r3, us[i]));
  };
  auto cost_of = [&](const std::vector<Quat>& R) {
    double c = 0.0;
    for (int i = 0; i < M; ++i) {
      const int s = seg[i];
      c += residual(i, R[s], R[s + 1], R[s + 2], R[s + 3]).squaredNorm();
    }
    return c;
  };

  double cost = cost_of(rot);
  double mu = 1e-4;
  int iterations = 0;
  const double h = 1e-7;
  for (int it = 0; it < options.max_iterations; ++it) {
    ++iterations;
    // Normal equations, block-banded: band[k][d] is the 3x3 block H(k, k+d).
    std::vector<std::array<Mat3, 4>> band(N);
    for (auto& row : band)
      for (Mat3& blk : row) blk.setZero();
    Eigen::VectorXd g = Eigen::VectorXd::Zero(3 * N);
    for (int i = 0; i < M; ++i) {
      const int s = seg[i];
      Quat q[4] = {rot[s], rot[s + 1], rot[s + 2], rot[s + 3]};
      const Vec3 r = residual(i, q[0], q[1], q[2], q[3]);
      // 3x12 Jacobian by central differences on the right perturbations
      // R_k Exp(delta_k); the LM fixed point does not depend on its accuracy.
      Eigen::Matrix<double, 3, 12> J;
      for (int a = 0; a < 4; ++a) {
        const Quat orig = q[a];
        for (int c = 0; c < 3; ++c) {
          Vec3 e = Vec3::Zero();
          e[c] = h;
          q[a] = orig * ExpQuat(e);
          const Vec3 rp = residual(i, q[0], q[1], q[2], q[3]);
          q[a] = orig * ExpQuat(-e);
          const Vec3 rm = residual(i, q[0], q[1], q[2], q[3]);
          J.col(3 * a + c) = (rp - rm) / (2.0 * h);
        }
        q[a] = orig;
      }
      for (int a = 0; a < 4; ++a) {
        g.segment<3>(3 * (s + a)) += J.block<3, 3>(0, 3 * a).transpose() * r;
        for (int c = a; c < 4; ++c)
          band[s + a][c - a] += J.block<3, 3>(0, 3 * a).transpose() * J.block<3, 3>(0, 3 * c);
      }
    }
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(static_cast<size_t>(N) * 63);
    for (int k = 0; k < N; ++k) {
      for (int d = 0; d < 4 && k + d < N; ++d) {
        for (int a = 0; a < 3; ++a) {
          for (int c = 0; c < 3; ++c) {
            const double v = band[k][d](a, c);
            trip.emplace_back(3 * k + a, 3 * (k + d) + c, v);
            if (d > 0) trip.emplace_back(3 * (k + d) + c, 3 * k + a, v);
          }
        }
      }
    }
    Eigen::VectorXd diag(3 * N);
    for (int k = 0; k < N; ++k) diag.segment<3>(3 * k) = band[k][0].diagonal();
    Eigen::SparseMatrix<double> H0(3 * N, 3 * N);
    H0.setFromTriplets(trip.begin(), trip.end());
    bool accepted = false;
    for (int attempt = 0; attempt < 10 && !accepted; ++attempt) {
      Eigen::SparseMatrix<double> H = H0;
      for (int k = 0; k < 3 * N; ++k) H.coeffRef(k, k) += mu * diag[k] + 1e-12;
      Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(H);
      if (ldlt.info() != Eigen::Success) {
        mu *= 10.0;
        continue;
      }
      const Eigen::VectorXd delta = ldlt.solve(-g);
      std::vector<Quat> cand(N);
      for (int k = 0; k < N; ++k)
        cand[k] = (rot[k] * ExpQuat(delta.segment<3>(3 * k))).normalized();
      const double new_cost = cost_of(cand);
      if (std::isfinite(new_cost) && new_cost <= cost) {
        const double rel = (cost - new_cost) / std::max(cost, 1e-300);
        rot.swap(cand);
        cost = new_cost;
        mu = std::max(mu / 3.0, 1e-10);
        accepted = true;
        if (rel < options.function_tolerance) it = options.max_iterations;  // converged
      } else {
        mu *= 5.0;
      }
    }
    if (!accepted) break;  // no descent possible: at a minimum to numerical precision
  }

  auto spline = Create(t_first, dt, std::move(rot), std::move(positions), t_first, t_last);
  if (!spline.ok()) return spline.status();
  if (report) {
    *report = spline->Residuals(poses);
    report->rotation_iterations = iterations;
  }
  return spline;
}

}  // namespace nerfvins::sim
