#include "server/estimator/propagator.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace nerfvins::estimator {
namespace {

// Quaternions as [w, x, y, z] (Hamilton).
using Q4 = Eigen::Matrix<double, 4, 1>;
using Mat4x3 = Eigen::Matrix<double, 4, 3>;

// q (x) p = L(q) p.
Mat4 LeftMat(const Q4& q) {
  Mat4 L;
  L << q[0], -q[1], -q[2], -q[3],  //
      q[1], q[0], -q[3], q[2],     //
      q[2], q[3], q[0], -q[1],     //
      q[3], -q[2], q[1], q[0];
  return L;
}
// q (x) p = R(p) q.
Mat4 RightMat(const Q4& p) {
  Mat4 R;
  R << p[0], -p[1], -p[2], -p[3],  //
      p[1], p[0], p[3], -p[2],     //
      p[2], -p[3], p[0], p[1],     //
      p[3], p[2], -p[1], p[0];
  return R;
}
Q4 Pure(const Vec3& w) { return Q4(0.0, w.x(), w.y(), w.z()); }
Mat3 RotOf(const Q4& q_unit) {
  return Quat(q_unit[0], q_unit[1], q_unit[2], q_unit[3]).toRotationMatrix();
}

// Normalizes m and returns the right-tangent derivative of R(m/|m|) given dm.
Mat3 TangentOfNormalized(const Q4& m, const Mat4x3& dm, Q4* q_unit) {
  const double n = m.norm();
  const Q4 q = m / n;
  *q_unit = q;
  const Mat4x3 dq = (Mat4::Identity() - q * q.transpose()) * dm / n;
  const Q4 qc(q[0], -q[1], -q[2], -q[3]);
  const Mat4x3 t = LeftMat(qc) * dq;
  return 2.0 * t.bottomRows<3>();
}

}  // namespace

Rk4Step ComputeRk4Step(const Vec3& w0, const Vec3& w1, const Vec3& a0, const Vec3& a1, double h,
                       bool with_jacobians) {
  Rk4Step s;
  const Vec3 wm = 0.5 * (w0 + w1);
  const Vec3 am = 0.5 * (a0 + a1);
  const Q4 one(1.0, 0.0, 0.0, 0.0);
  const Q4 m1 = one;
  const Q4 k1 = 0.5 * LeftMat(m1) * Pure(w0);
  const Q4 m2 = one + 0.5 * h * k1;
  const Q4 k2 = 0.5 * LeftMat(m2) * Pure(wm);
  const Q4 m3 = one + 0.5 * h * k2;
  const Q4 k3 = 0.5 * LeftMat(m3) * Pure(wm);
  const Q4 m4 = one + h * k3;
  const Q4 k4 = 0.5 * LeftMat(m4) * Pure(w1);
  const Q4 M = one + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);

  if (!with_jacobians) {
    s.dR = RotOf(M.normalized());
    const Mat3 R2 = RotOf(m2.normalized()), R3 = RotOf(m3.normalized()),
               R4 = RotOf(m4.normalized());
    const Vec3 s1 = a0, s2 = R2 * am, s3 = R3 * am, s4 = R4 * a1;
    s.dv = (h / 6.0) * (s1 + 2.0 * s2 + 2.0 * s3 + s4);
    s.dp = (h * h / 6.0) * (s1 + s2 + s3);
    return s;
  }

  // d/db_g of the stages (dw/db_g = -I): d(q (x) (0,w)) = R((0,w)) dq + L(q)[:,1:4] dw.
  const Mat4x3 dk1 = 0.5 * (-LeftMat(m1).rightCols<3>());
  const Mat4x3 dm2 = 0.5 * h * dk1;
  const Mat4x3 dk2 = 0.5 * (RightMat(Pure(wm)) * dm2 - LeftMat(m2).rightCols<3>());
  const Mat4x3 dm3 = 0.5 * h * dk2;
  const Mat4x3 dk3 = 0.5 * (RightMat(Pure(wm)) * dm3 - LeftMat(m3).rightCols<3>());
  const Mat4x3 dm4 = h * dk3;
  const Mat4x3 dk4 = 0.5 * (RightMat(Pure(w1)) * dm4 - LeftMat(m4).rightCols<3>());
  const Mat4x3 dM = (h / 6.0) * (dk1 + 2.0 * dk2 + 2.0 * dk3 + dk4);

  Q4 qM, q2, q3, q4;
  s.dR_dbg = TangentOfNormalized(M, dM, &qM);
  const Mat3 J2 = TangentOfNormalized(m2, dm2, &q2);
  const Mat3 J3 = TangentOfNormalized(m3, dm3, &q3);
  const Mat3 J4 = TangentOfNormalized(m4, dm4, &q4);
  s.dR = RotOf(qM);
  const Mat3 R2 = RotOf(q2), R3 = RotOf(q3), R4 = RotOf(q4);
  const Vec3 s1 = a0, s2 = R2 * am, s3 = R3 * am, s4 = R4 * a1;
  s.dv = (h / 6.0) * (s1 + 2.0 * s2 + 2.0 * s3 + s4);
  s.dp = (h * h / 6.0) * (s1 + s2 + s3);
  // d s_i / db_g = -R_i [a_i]x J_i (s_1 does not depend on b_g); d s_i / db_a = -R_i.
  const Mat3 ds2_bg = -R2 * Skew(am) * J2;
  const Mat3 ds3_bg = -R3 * Skew(am) * J3;
  const Mat3 ds4_bg = -R4 * Skew(a1) * J4;
  s.dv_dbg = (h / 6.0) * (2.0 * ds2_bg + 2.0 * ds3_bg + ds4_bg);
  s.dp_dbg = (h * h / 6.0) * (ds2_bg + ds3_bg);
  s.dv_dba = -(h / 6.0) * (Mat3::Identity() + 2.0 * R2 + 2.0 * R3 + R4);
  s.dp_dba = -(h * h / 6.0) * (Mat3::Identity() + R2 + R3);
  return s;
}

Result<std::vector<ImuKnot>> SelectImuKnots(const std::deque<ImuSample>& buffer, int64_t epoch_ns,
                                            double t_from, double t_to,
                                            double max_extrapolation_s) {
  auto fmt = [](double t) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(6) << t;
    return os.str();
  };
  if (!(t_to >= t_from)) {
    return InvalidArgumentError("propagation target " + fmt(t_to) + " s is before the state time " +
                                fmt(t_from) + " s");
  }
  if (buffer.empty()) return OutOfRangeError("no IMU data to propagate with");
  auto tsec = [&](const ImuSample& s) { return static_cast<double>(s.t_ns - epoch_ns) * 1e-9; };
  if (tsec(buffer.front()) > t_from + 1e-9) {
    return OutOfRangeError("IMU buffer starts at " + fmt(tsec(buffer.front())) +
                           " s, after the state time " + fmt(t_from) + " s");
  }
  const double t_last = tsec(buffer.back());
  if (t_to > t_last + max_extrapolation_s) {
    return OutOfRangeError(
        "IMU data ends at " + fmt(t_last) + " s, before the propagation target " + fmt(t_to) +
        " s (more than max_imu_extrapolation_s = " + fmt(max_extrapolation_s) + " s)");
  }
  // Measurement at t by linear interpolation (held after the last sample).
  auto at = [&](size_t i_after, double t) {
    ImuKnot k;
    k.t = t;
    if (i_after >= buffer.size()) {
      k.gyro = buffer.back().gyro;
      k.accel = buffer.back().accel;
      return k;
    }
    if (i_after == 0) {
      k.gyro = buffer.front().gyro;
      k.accel = buffer.front().accel;
      return k;
    }
    const ImuSample& a = buffer[i_after - 1];
    const ImuSample& b = buffer[i_after];
    const double ta = tsec(a), tb = tsec(b);
    const double u = tb > ta ? std::clamp((t - ta) / (tb - ta), 0.0, 1.0) : 1.0;
    k.gyro = (1.0 - u) * a.gyro + u * b.gyro;
    k.accel = (1.0 - u) * a.accel + u * b.accel;
    return k;
  };
  std::vector<ImuKnot> knots;
  // First sample with time >= t_from.
  size_t i = std::lower_bound(buffer.begin(), buffer.end(), t_from,
                              [&](const ImuSample& s, double t) { return tsec(s) < t; }) -
             buffer.begin();
  knots.push_back(at(i, t_from));
  if (t_to == t_from) return knots;
  for (; i < buffer.size() && tsec(buffer[i]) < t_to; ++i) {
    const double t = tsec(buffer[i]);
    if (t <= knots.back().t) continue;
    ImuKnot k;
    k.t = t;
    k.gyro = buffer[i].gyro;
    k.accel = buffer[i].accel;
    knots.push_back(k);
  }
  if (t_to > knots.back().t) knots.push_back(at(i, t_to));
  return knots;
}

ImuState PropagateMean(const ImuState& x, const std::vector<ImuKnot>& knots, double gravity) {
  ImuState y = x;
  const Vec3 g(0, 0, -gravity);
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    const double h = knots[k + 1].t - knots[k].t;
    if (h <= 0) continue;
    const Rk4Step s =
        ComputeRk4Step(knots[k].gyro - x.bias_gyro, knots[k + 1].gyro - x.bias_gyro,
                       knots[k].accel - x.bias_accel, knots[k + 1].accel - x.bias_accel, h, false);
    y.p_world_imu += y.v_world_imu * h + 0.5 * g * h * h + y.R_world_imu * s.dp;
    y.v_world_imu += g * h + y.R_world_imu * s.dv;
    y.R_world_imu = y.R_world_imu * s.dR;
  }
  y.R_world_imu = Reorthonormalize(y.R_world_imu);
  return y;
}

Propagation PropagateWithCovariance(const ImuState& x, const ImuState* x_fej,
                                    const std::vector<ImuKnot>& knots, const ImuNoise& noise,
                                    double gravity) {
  Propagation out;
  const Vec3 g(0, 0, -gravity);
  const Vec3& bg = x.bias_gyro;
  const Vec3& ba = x.bias_accel;

  // Preintegrated quantities in the frame of the interval start.
  Mat3 A = Mat3::Identity();
  Vec3 V = Vec3::Zero(), Pp = Vec3::Zero();
  Mat3 JA_bg = Mat3::Zero(), JV_bg = Mat3::Zero(), JV_ba = Mat3::Zero(), JP_bg = Mat3::Zero(),
       JP_ba = Mat3::Zero();
  double T = 0;

  Mat15 D = Mat15::Zero();
  D.block<3, 3>(0, 0).diagonal().setConstant(noise.gyro_noise_density * noise.gyro_noise_density);
  D.block<3, 3>(6, 6).diagonal().setConstant(noise.accel_noise_density * noise.accel_noise_density);
  D.block<3, 3>(9, 9).diagonal().setConstant(noise.gyro_random_walk * noise.gyro_random_walk);
  D.block<3, 3>(12, 12).diagonal().setConstant(noise.accel_random_walk * noise.accel_random_walk);
  Mat15 Q = Mat15::Zero();

  const Mat3& R0 = x.R_world_imu;
  for (size_t k = 0; k + 1 < knots.size(); ++k) {
    const double h = knots[k + 1].t - knots[k].t;
    if (h <= 0) continue;
    const Rk4Step s = ComputeRk4Step(knots[k].gyro - bg, knots[k + 1].gyro - bg,
                                     knots[k].accel - ba, knots[k + 1].accel - ba, h, true);
    // Step transition in world error coordinates, linearized at the current mean.
    const Mat3 Rj = R0 * A;
    Mat15 Phi_s = Mat15::Identity();
    Phi_s.block<3, 3>(0, 0) = s.dR.transpose();
    Phi_s.block<3, 3>(0, 9) = s.dR_dbg;
    Phi_s.block<3, 3>(3, 0) = -Rj * Skew(s.dp);
    Phi_s.block<3, 3>(3, 6) = h * Mat3::Identity();
    Phi_s.block<3, 3>(3, 9) = Rj * s.dp_dbg;
    Phi_s.block<3, 3>(3, 12) = Rj * s.dp_dba;
    Phi_s.block<3, 3>(6, 0) = -Rj * Skew(s.dv);
    Phi_s.block<3, 3>(6, 9) = Rj * s.dv_dbg;
    Phi_s.block<3, 3>(6, 12) = Rj * s.dv_dba;
    const Mat15 PhiD = Phi_s * D;
    Q = (Phi_s * Q * Phi_s.transpose()).eval() + 0.5 * h * (PhiD * Phi_s.transpose() + D);

    // Compose the preintegration (old A, V, J's on the right-hand sides).
    JP_bg += JV_bg * h - A * Skew(s.dp) * JA_bg + A * s.dp_dbg;
    JP_ba += JV_ba * h + A * s.dp_dba;
    JV_bg += -A * Skew(s.dv) * JA_bg + A * s.dv_dbg;
    JV_ba += A * s.dv_dba;
    JA_bg = s.dR.transpose() * JA_bg + s.dR_dbg;
    Pp += V * h + A * s.dp;
    V += A * s.dv;
    A = A * s.dR;
    T += h;
  }
  A = Reorthonormalize(A);

  out.x = x;
  out.x.R_world_imu = Reorthonormalize(R0 * A);
  out.x.v_world_imu = x.v_world_imu + g * T + R0 * V;
  out.x.p_world_imu = x.p_world_imu + x.v_world_imu * T + 0.5 * g * T * T + R0 * Pp;
  if (!knots.empty()) {
    out.omega_end = knots.back().gyro - bg;
    out.accel_end = knots.back().accel - ba;
  }

  const ImuState& x0 = x_fej ? *x_fej : x;
  const Mat3& Rf = x0.R_world_imu;
  const ImuState& x1 = out.x;
  Mat15& Phi = out.Phi;
  Phi.setIdentity();
  Phi.block<3, 3>(0, 0) = x1.R_world_imu.transpose() * Rf;
  Phi.block<3, 3>(0, 9) = JA_bg;
  Phi.block<3, 3>(3, 0) =
      -Skew(x1.p_world_imu - x0.p_world_imu - x0.v_world_imu * T - 0.5 * g * T * T) * Rf;
  Phi.block<3, 3>(3, 6) = T * Mat3::Identity();
  Phi.block<3, 3>(3, 9) = Rf * JP_bg;
  Phi.block<3, 3>(3, 12) = Rf * JP_ba;
  Phi.block<3, 3>(6, 0) = -Skew(x1.v_world_imu - x0.v_world_imu - g * T) * Rf;
  Phi.block<3, 3>(6, 9) = Rf * JV_bg;
  Phi.block<3, 3>(6, 12) = Rf * JV_ba;
  out.Q = 0.5 * (Q + Q.transpose());
  return out;
}

void PropagateCovariance(const Mat15& Phi, const Mat15& Q, MatrixXd* P) {
  MatrixXd& M = *P;
  const int n = static_cast<int>(M.rows());
  const Mat15 Pii = M.topLeftCorner<15, 15>();
  M.topLeftCorner<15, 15>() = Phi * Pii * Phi.transpose() + Q;
  if (n > 15) {
    const MatrixXd rest = Phi * M.topRightCorner(15, n - 15);
    M.topRightCorner(15, n - 15) = rest;
    M.bottomLeftCorner(n - 15, 15) = rest.transpose();
  }
  M.topLeftCorner<15, 15>() =
      0.5 * (M.topLeftCorner<15, 15>() + M.topLeftCorner<15, 15>().transpose()).eval();
}

}  // namespace nerfvins::estimator
