#include "tools/eval/eval.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

namespace nerfvins::eval {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kRadToDeg = 180.0 / M_PI;

std::string Fmt(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Fmt(const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  va_list copy;
  va_copy(copy, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, copy);
  va_end(copy);
  std::string out(n > 0 ? static_cast<size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(out.data(), out.size() + 1, fmt, args);
  va_end(args);
  return out;
}

std::string VecStr(const Vec3& v, int decimals = 3) {
  return Fmt("(%.*f, %.*f, %.*f)", decimals, v.x(), decimals, v.y(), decimals, v.z());
}

bool IsFinitePose(const SE3d& T) { return T.p().allFinite() && T.q().coeffs().allFinite(); }

Vec3 Mean(const std::vector<Vec3>& pts) {
  Vec3 m = Vec3::Zero();
  for (const Vec3& p : pts) m += p;
  return m / static_cast<double>(pts.size());
}

// Rejects point sets whose positions are (numerically) all identical, and,
// when asked, collinear ones. `which` names the set in the message.
Status CheckSpread(const std::vector<Vec3>& pts, const std::string& which, bool need_noncollinear,
                   const std::string& mode) {
  const Vec3 mu = Mean(pts);
  Mat3 scatter = Mat3::Zero();
  for (const Vec3& p : pts) scatter += (p - mu) * (p - mu).transpose();
  scatter /= static_cast<double>(pts.size());
  const Eigen::SelfAdjointEigenSolver<Mat3> eig(scatter);
  const Vec3 lambda = eig.eigenvalues().cwiseMax(0.0);  // ascending
  const double tiny = 1e-9 * (1.0 + mu.norm());
  if (lambda(2) <= tiny * tiny) {
    return InvalidArgumentError(
        Fmt("%s alignment: all %zu %s positions are identical (%s m); the "
            "alignment is degenerate (use --align none)",
            mode.c_str(), pts.size(), which.c_str(), VecStr(mu).c_str()));
  }
  if (need_noncollinear && lambda(1) <= 1e-12 * lambda(2)) {
    return InvalidArgumentError(
        Fmt("%s alignment: the %zu %s positions are collinear, so the "
            "rotation about that line is not determined (use --align "
            "posyaw or none)",
            mode.c_str(), pts.size(), which.c_str()));
  }
  return Status::Ok();
}

std::vector<Vec3> Positions(const std::vector<StampedPose>& poses) {
  std::vector<Vec3> out;
  out.reserve(poses.size());
  for (const StampedPose& p : poses) out.push_back(p.T_world_body.p());
  return out;
}

// Rotation error angle of `a^-1 b`, in degrees.
double AngleDeg(const Quat& a, const Quat& b) {
  return LogQuat(a.conjugate() * b).norm() * kRadToDeg;
}

std::vector<RpeSegment> ComputeRpe(const std::vector<SE3d>& T_gt, const std::vector<SE3d>& T_est,
                                   const std::vector<double>& t_s,
                                   const std::vector<double>& lengths_m) {
  const size_t n = T_gt.size();
  std::vector<double> dist(n, 0.0);  // travelled distance along the ground truth
  for (size_t k = 1; k < n; ++k) dist[k] = dist[k - 1] + (T_gt[k].p() - T_gt[k - 1].p()).norm();

  std::vector<RpeSegment> out;
  out.reserve(lengths_m.size());
  for (const double length : lengths_m) {
    RpeSegment seg;
    seg.length_m = length;
    size_t j = 0;
    for (size_t i = 0; i < n; ++i) {
      if (j <= i) j = i + 1;
      while (j < n && dist[j] - dist[i] < length) ++j;
      if (j >= n) break;  // later starts have even less distance left
      const SE3d dT_gt = T_gt[i].inverse() * T_gt[j];
      const SE3d dT_est = T_est[i].inverse() * T_est[j];
      seg.start_t_s.push_back(t_s[i]);
      seg.trans_err_cm.push_back((dT_gt.p() - dT_est.p()).norm() * 100.0);
      seg.rot_err_deg.push_back(AngleDeg(dT_est.q(), dT_gt.q()));
    }
    seg.trans_cm = ComputeErrorStats(seg.trans_err_cm);
    seg.rot_deg = ComputeErrorStats(seg.rot_err_deg);
    out.push_back(std::move(seg));
  }
  return out;
}

// NEES x^T P^-1 x, or NaN when P is not symmetric positive definite / finite.
double Nees(const Vec3& x, const Mat3& P) {
  if (!P.allFinite()) return kNaN;
  const Mat3 sym = 0.5 * (P + P.transpose());
  const Eigen::LLT<Mat3> llt(sym);
  if (llt.info() != Eigen::Success) return kNaN;
  // LLT succeeds on some semidefinite matrices; require a usable pivot.
  const Mat3 L = llt.matrixL();
  if (L.diagonal().minCoeff() <= 1e-12 * std::sqrt(sym.diagonal().maxCoeff())) return kNaN;
  return x.dot(llt.solve(x));
}

nlohmann::json Num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json NumArray(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}

nlohmann::json VecArray(const std::vector<Vec3>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (const Vec3& p : v) a.push_back({p.x(), p.y(), p.z()});
  return a;
}

nlohmann::json StatsJson(const ErrorStats& s) {
  return {{"count", s.count},
          {"rmse", Num(s.rmse)},
          {"mean", Num(s.mean)},
          {"median", Num(s.median)},
          {"max", Num(s.max)}};
}

std::string NumOrNa(double v, int width, int decimals) {
  if (!std::isfinite(v)) return Fmt("%*s", width, "n/a");
  return Fmt("%*.*f", width, decimals, v);
}

}  // namespace

// ---- Names and parsing --------------------------------------------------------

const char* AlignModeName(AlignMode mode) {
  switch (mode) {
    case AlignMode::kPosYaw:
      return "posyaw";
    case AlignMode::kSE3:
      return "se3";
    case AlignMode::kSim3:
      return "sim3";
    case AlignMode::kNone:
      return "none";
  }
  return "unknown";
}

Result<AlignMode> ParseAlignMode(const std::string& name) {
  for (AlignMode m : {AlignMode::kPosYaw, AlignMode::kSE3, AlignMode::kSim3, AlignMode::kNone}) {
    if (name == AlignModeName(m)) return m;
  }
  return InvalidArgumentError("unknown alignment '" + name +
                              "' (expected one of: posyaw, se3, sim3, none)");
}

Result<std::vector<double>> ParseNumberList(const std::string& text) {
  std::vector<double> out;
  size_t start = 0;
  size_t index = 0;
  while (start <= text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    std::string token = text.substr(start, end - start);
    const auto first = token.find_first_not_of(" \t");
    const auto last = token.find_last_not_of(" \t");
    token = first == std::string::npos ? std::string() : token.substr(first, last - first + 1);
    if (token.empty()) {
      return InvalidArgumentError(Fmt("entry %zu of '%s' is empty", index + 1, text.c_str()));
    }
    errno = 0;
    char* parse_end = nullptr;
    const double v = std::strtod(token.c_str(), &parse_end);
    if (parse_end != token.c_str() + token.size() || errno == ERANGE || !std::isfinite(v)) {
      return InvalidArgumentError(Fmt("entry %zu of '%s' is not a finite number: '%s'", index + 1,
                                      text.c_str(), token.c_str()));
    }
    out.push_back(v);
    ++index;
    start = end + 1;
  }
  return out;
}

Status EvalOptions::Validate() const {
  if (!(std::isfinite(max_dt_s) && max_dt_s > 0.0)) {
    return InvalidArgumentError(Fmt("eval.max_dt_s must be > 0 (seconds), got %g", max_dt_s));
  }
  for (size_t i = 0; i < rpe_segments_m.size(); ++i) {
    const double v = rpe_segments_m[i];
    if (!(std::isfinite(v) && v > 0.0)) {
      return InvalidArgumentError(
          Fmt("eval.rpe_segments_m[%zu] must be a finite length > 0 (metres), got %g", i, v));
    }
    for (size_t k = 0; k < i; ++k) {
      if (rpe_segments_m[k] == v) {
        return InvalidArgumentError(
            Fmt("eval.rpe_segments_m[%zu] = %g duplicates entry %zu", i, v, k));
      }
    }
  }
  for (size_t i = 0; i < recall_thresholds_cm.size(); ++i) {
    const double v = recall_thresholds_cm[i];
    if (!(std::isfinite(v) && v > 0.0)) {
      return InvalidArgumentError(
          Fmt("eval.recall_thresholds_cm[%zu] must be a finite threshold > 0 (cm), got %g", i, v));
    }
  }
  return Status::Ok();
}

// ---- Association ----------------------------------------------------------------

Result<Association> AssociateByTime(const std::vector<StampedPose>& est,
                                    const std::vector<StampedPose>& gt, double max_dt_s) {
  if (!(std::isfinite(max_dt_s) && max_dt_s > 0.0)) {
    return InvalidArgumentError(Fmt("association: max_dt_s must be > 0, got %g", max_dt_s));
  }
  if (est.empty()) return InvalidArgumentError("association: the estimate has no poses");
  if (gt.empty()) return InvalidArgumentError("association: the ground truth has no poses");
  for (size_t i = 0; i < est.size(); ++i) {
    if (!std::isfinite(est[i].t_s)) {
      return InvalidArgumentError(Fmt("association: estimate pose %zu has a non-finite stamp", i));
    }
  }
  for (size_t i = 0; i < gt.size(); ++i) {
    if (!std::isfinite(gt[i].t_s)) {
      return InvalidArgumentError(
          Fmt("association: ground-truth pose %zu has a non-finite stamp", i));
    }
  }
  auto sorted_order = [](const std::vector<StampedPose>& poses) {
    std::vector<size_t> order(poses.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return poses[a].t_s < poses[b].t_s; });
    return order;
  };
  const std::vector<size_t> est_order = sorted_order(est);
  const std::vector<size_t> gt_order = sorted_order(gt);
  std::vector<double> gt_t(gt.size());
  for (size_t k = 0; k < gt.size(); ++k) gt_t[k] = gt[gt_order[k]].t_s;

  Association a;
  a.num_est_input = est.size();
  a.num_gt_input = gt.size();
  for (const size_t ei : est_order) {
    const double t = est[ei].t_s;
    const auto it = std::lower_bound(gt_t.begin(), gt_t.end(), t);
    size_t best = gt.size();
    double best_dt = std::numeric_limits<double>::infinity();
    if (it != gt_t.begin()) {  // the previous stamp wins ties
      best = static_cast<size_t>(it - gt_t.begin()) - 1;
      best_dt = t - gt_t[best];
    }
    if (it != gt_t.end() && *it - t < best_dt) {
      best = static_cast<size_t>(it - gt_t.begin());
      best_dt = *it - t;
    }
    if (best < gt.size() && best_dt <= max_dt_s) {
      a.est.push_back(est[ei]);
      a.gt.push_back(gt[gt_order[best]]);
      a.max_abs_dt_s = std::max(a.max_abs_dt_s, best_dt);
    } else {
      ++a.num_unmatched;
    }
  }
  if (a.est.empty()) {
    return InvalidArgumentError(
        Fmt("association: none of the %zu estimate poses (t = %.6f .. %.6f s) has a ground-truth "
            "pose (t = %.6f .. %.6f s, %zu poses) within %g s",
            est.size(), est[est_order.front()].t_s, est[est_order.back()].t_s, gt_t.front(),
            gt_t.back(), gt.size(), max_dt_s));
  }
  return a;
}

// ---- Alignment ----------------------------------------------------------------------

Result<Sim3d> AlignUmeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst,
                           bool with_scale) {
  const std::string mode = with_scale ? "sim3" : "se3";
  if (src.size() != dst.size()) {
    return InvalidArgumentError(Fmt("%s alignment: %zu source but %zu target positions",
                                    mode.c_str(), src.size(), dst.size()));
  }
  if (src.size() < 3) {
    return InvalidArgumentError(
        Fmt("%s alignment needs at least 3 associated poses, got %zu", mode.c_str(), src.size()));
  }
  NV_RETURN_IF_ERROR(CheckSpread(src, "estimate", true, mode));
  NV_RETURN_IF_ERROR(CheckSpread(dst, "ground-truth", true, mode));
  Eigen::Matrix3Xd S(3, src.size()), D(3, dst.size());
  for (size_t i = 0; i < src.size(); ++i) {
    S.col(static_cast<Eigen::Index>(i)) = src[i];
    D.col(static_cast<Eigen::Index>(i)) = dst[i];
  }
  const Mat4 T = Eigen::umeyama(S, D, with_scale);
  const Mat3 sR = T.block<3, 3>(0, 0);
  const double s = std::cbrt(sR.determinant());
  if (!(std::isfinite(s) && s > 0.0) || !T.allFinite()) {
    return InternalError(
        Fmt("%s alignment: Umeyama returned a non-finite or non-positive scale "
            "(%g)",
            mode.c_str(), s));
  }
  return Sim3d(with_scale ? s : 1.0, Quat(NearestRotation(sR / s)), T.block<3, 1>(0, 3));
}

Result<Sim3d> AlignPositionYaw(const std::vector<Vec3>& src, const std::vector<Vec3>& dst) {
  if (src.size() != dst.size()) {
    return InvalidArgumentError(
        Fmt("posyaw alignment: %zu source but %zu target positions", src.size(), dst.size()));
  }
  if (src.empty()) return InvalidArgumentError("posyaw alignment: no associated poses");
  const Vec3 mu_s = Mean(src);
  const Vec3 mu_d = Mean(dst);
  double c = 0.0, d = 0.0, ss = 0.0, sd = 0.0;  // sums: cross, dot, |a_xy|^2, |b_xy|^2
  for (size_t i = 0; i < src.size(); ++i) {
    const Vec3 a = src[i] - mu_s;
    const Vec3 b = dst[i] - mu_d;
    c += a.x() * b.y() - a.y() * b.x();
    d += a.x() * b.x() + a.y() * b.y();
    ss += a.x() * a.x() + a.y() * a.y();
    sd += b.x() * b.x() + b.y() * b.y();
  }
  const double n = static_cast<double>(src.size());
  auto degenerate = [&](const char* which, const Vec3& mu) {
    return InvalidArgumentError(Fmt(
        "posyaw alignment: the horizontal (x-y) positions of all %zu %s poses are identical (%s "
        "m), so the yaw is not determined; the alignment is degenerate (use --align none)",
        src.size(), which, VecStr(mu).c_str()));
  };
  const double tiny_s = 1e-9 * (1.0 + mu_s.norm());
  const double tiny_d = 1e-9 * (1.0 + mu_d.norm());
  if (ss / n <= tiny_s * tiny_s) return degenerate("estimate", mu_s);
  if (sd / n <= tiny_d * tiny_d) return degenerate("ground-truth", mu_d);
  if (std::hypot(c, d) <= 1e-12 * std::sqrt(ss * sd)) {
    return InvalidArgumentError(
        "posyaw alignment: the horizontal positions of the estimate and the ground truth are "
        "uncorrelated, so the yaw is not determined");
  }
  const double yaw = std::atan2(c, d);
  const Quat q(Eigen::AngleAxisd(yaw, Vec3::UnitZ()));
  return Sim3d(1.0, q, mu_d - q * mu_s);
}

Result<Sim3d> AlignTrajectories(const std::vector<StampedPose>& est,
                                const std::vector<StampedPose>& gt, AlignMode mode) {
  if (est.size() != gt.size()) {
    return InvalidArgumentError(
        Fmt("alignment: %zu estimate but %zu ground-truth poses", est.size(), gt.size()));
  }
  switch (mode) {
    case AlignMode::kNone:
      return Sim3d::Identity();
    case AlignMode::kPosYaw:
      return AlignPositionYaw(Positions(est), Positions(gt));
    case AlignMode::kSE3:
      return AlignUmeyama(Positions(est), Positions(gt), false);
    case AlignMode::kSim3:
      return AlignUmeyama(Positions(est), Positions(gt), true);
  }
  return InvalidArgumentError("alignment: unknown mode");
}

// ---- Metrics --------------------------------------------------------------------------

ErrorStats ComputeErrorStats(const std::vector<double>& values) {
  ErrorStats s;
  s.count = values.size();
  if (values.empty()) {
    s.rmse = s.mean = s.median = s.max = kNaN;
    return s;
  }
  double sum = 0.0, sum_sq = 0.0, mx = -std::numeric_limits<double>::infinity();
  for (double v : values) {
    sum += v;
    sum_sq += v * v;
    mx = std::max(mx, v);
  }
  const double n = static_cast<double>(values.size());
  s.mean = sum / n;
  s.rmse = std::sqrt(sum_sq / n);
  s.max = mx;
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const size_t mid = sorted.size() / 2;
  s.median = sorted.size() % 2 == 1 ? sorted[mid] : 0.5 * (sorted[mid - 1] + sorted[mid]);
  return s;
}

std::vector<double> RecallPercent(const std::vector<double>& values,
                                  const std::vector<double>& thresholds) {
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  std::vector<double> out;
  out.reserve(thresholds.size());
  for (double th : thresholds) {
    if (sorted.empty()) {
      out.push_back(0.0);
      continue;
    }
    const auto within = std::upper_bound(sorted.begin(), sorted.end(), th) - sorted.begin();
    out.push_back(100.0 * static_cast<double>(within) / static_cast<double>(sorted.size()));
  }
  return out;
}

Result<EvalReport> EvaluateTrajectories(const std::vector<StampedPose>& est,
                                        const std::vector<StampedPose>& gt,
                                        const EvalOptions& options) {
  NV_RETURN_IF_ERROR(options.Validate());
  NV_ASSIGN_OR_RETURN(Association assoc, AssociateByTime(est, gt, options.max_dt_s));
  const size_t n = assoc.est.size();
  for (size_t i = 0; i < n; ++i) {
    if (!IsFinitePose(assoc.est[i].T_world_body)) {
      return InvalidArgumentError(
          Fmt("estimate pose at t = %.6f s has a non-finite position or orientation",
              assoc.est[i].t_s));
    }
    if (!IsFinitePose(assoc.gt[i].T_world_body)) {
      return InvalidArgumentError(
          Fmt("ground-truth pose at t = %.6f s has a non-finite position or orientation",
              assoc.gt[i].t_s));
    }
  }
  NV_ASSIGN_OR_RETURN(const Sim3d S, AlignTrajectories(assoc.est, assoc.gt, options.align));

  EvalReport r;
  r.name = options.name;
  r.align = options.align;
  r.max_dt_s = options.max_dt_s;
  r.num_est = assoc.num_est_input;
  r.num_gt = assoc.num_gt_input;
  r.num_associated = n;
  r.num_unmatched = assoc.num_unmatched;
  r.max_abs_dt_s = assoc.max_abs_dt_s;
  r.T_gt_est = S;
  r.duration_s = assoc.est.back().t_s - assoc.est.front().t_s;

  const Mat3 R_align = S.R();
  const double s2 = S.scale() * S.scale();
  std::vector<SE3d> T_gt(n), T_est(n);
  std::vector<double> nees_ori_used, nees_pos_used;
  r.t_s.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    T_gt[i] = assoc.gt[i].T_world_body;
    T_est[i] = S * assoc.est[i].T_world_body;
    const Vec3 e_p = T_gt[i].p() - T_est[i].p();
    const Vec3 dtheta = LogQuat(T_est[i].q().conjugate() * T_gt[i].q());
    r.t_s.push_back(assoc.est[i].t_s);
    r.trans_err_cm.push_back(e_p.norm() * 100.0);
    r.rot_err_deg.push_back(dtheta.norm() * kRadToDeg);
    r.p_gt.push_back(T_gt[i].p());
    r.p_est_aligned.push_back(T_est[i].p());

    double nees_ori = kNaN, nees_pos = kNaN;
    if (assoc.est[i].cov_rotation) {
      nees_ori = Nees(dtheta, *assoc.est[i].cov_rotation);
      if (std::isfinite(nees_ori))
        nees_ori_used.push_back(nees_ori);
      else
        ++r.nees.skipped;
    }
    if (assoc.est[i].cov_position) {
      const Mat3 P = s2 * R_align * (*assoc.est[i].cov_position) * R_align.transpose();
      nees_pos = Nees(e_p, P);
      if (std::isfinite(nees_pos))
        nees_pos_used.push_back(nees_pos);
      else
        ++r.nees.skipped;
    }
    r.nees_ori.push_back(nees_ori);
    r.nees_pos.push_back(nees_pos);
  }
  r.nees.count_ori = nees_ori_used.size();
  r.nees.count_pos = nees_pos_used.size();
  r.nees.mean_ori = ComputeErrorStats(nees_ori_used).mean;
  r.nees.mean_pos = ComputeErrorStats(nees_pos_used).mean;

  for (size_t k = 1; k < n; ++k) r.gt_length_m += (T_gt[k].p() - T_gt[k - 1].p()).norm();
  r.ate_trans_cm = ComputeErrorStats(r.trans_err_cm);
  r.ate_rot_deg = ComputeErrorStats(r.rot_err_deg);
  r.rpe = ComputeRpe(T_gt, T_est, r.t_s, options.rpe_segments_m);
  const std::vector<double> pct = RecallPercent(r.trans_err_cm, options.recall_thresholds_cm);
  for (size_t k = 0; k < pct.size(); ++k)
    r.recall.push_back({options.recall_thresholds_cm[k], pct[k]});
  return r;
}

// ---- Output ------------------------------------------------------------------------------

std::string FormatReport(const EvalReport& r) {
  std::ostringstream o;
  o << "== " << r.name << " ==\n";
  o << Fmt(
      "association: %zu of %zu estimate poses matched to %zu ground-truth poses (%zu "
      "unmatched), max |dt| %.2f ms (limit %.2f ms)\n",
      r.num_associated, r.num_est, r.num_gt, r.num_unmatched, r.max_abs_dt_s * 1e3,
      r.max_dt_s * 1e3);
  const Vec3 aa = LogQuat(r.T_gt_est.q());
  const double angle = aa.norm();
  const Vec3 axis = angle > 0.0 ? Vec3(aa / angle) : Vec3::UnitZ();
  o << Fmt("alignment %s: rotation %.4f deg about %s, translation %s m, scale %.6f\n",
           AlignModeName(r.align), angle * kRadToDeg, VecStr(axis, 3).c_str(),
           VecStr(r.T_gt_est.p(), 4).c_str(), r.T_gt_est.scale());
  o << Fmt("trajectory: %.2f s, %.3f m travelled (ground truth)\n\n", r.duration_s, r.gt_length_m);

  o << Fmt("%-16s %10s %10s %10s %10s\n", "", "rmse", "mean", "median", "max");
  auto ate_row = [&](const char* label, const ErrorStats& s) {
    o << Fmt("%-16s %s %s %s %s\n", label, NumOrNa(s.rmse, 10, 4).c_str(),
             NumOrNa(s.mean, 10, 4).c_str(), NumOrNa(s.median, 10, 4).c_str(),
             NumOrNa(s.max, 10, 4).c_str());
  };
  ate_row("ATE rot [deg]", r.ate_rot_deg);
  ate_row("ATE pos [cm]", r.ate_trans_cm);

  if (!r.rpe.empty()) {
    o << "\n"
      << Fmt("%-10s %7s %10s %10s %10s %10s %10s %10s\n", "RPE len[m]", "count", "pos mean",
             "median", "rmse", "rot mean", "median", "rmse")
      << Fmt("%-10s %7s %10s %10s %10s %10s %10s %10s\n", "", "", "[cm]", "[cm]", "[cm]", "[deg]",
             "[deg]", "[deg]");
    for (const RpeSegment& seg : r.rpe) {
      o << Fmt(
          "%-10g %7zu %s %s %s %s %s %s\n", seg.length_m, seg.trans_cm.count,
          NumOrNa(seg.trans_cm.mean, 10, 4).c_str(), NumOrNa(seg.trans_cm.median, 10, 4).c_str(),
          NumOrNa(seg.trans_cm.rmse, 10, 4).c_str(), NumOrNa(seg.rot_deg.mean, 10, 4).c_str(),
          NumOrNa(seg.rot_deg.median, 10, 4).c_str(), NumOrNa(seg.rot_deg.rmse, 10, 4).c_str());
    }
  }

  o << "\n";
  if (r.nees.available()) {
    o << Fmt("NEES (3-DoF, expect 3): orientation %s over %zu poses, position %s over %zu poses",
             NumOrNa(r.nees.mean_ori, 0, 3).c_str(), r.nees.count_ori,
             NumOrNa(r.nees.mean_pos, 0, 3).c_str(), r.nees.count_pos);
    if (r.nees.skipped > 0)
      o << Fmt(" (%zu covariances not positive definite, skipped)", r.nees.skipped);
    o << "\n";
  } else {
    o << "NEES: n/a (the estimate has no covariance columns)\n";
  }
  if (!r.recall.empty()) {
    o << "recall (position error <=):";
    for (const RecallPoint& p : r.recall) o << Fmt("  %gcm %.1f%%", p.threshold_cm, p.percent);
    o << "\n";
  }
  return o.str();
}

nlohmann::json ToJson(const EvalReport& r) {
  nlohmann::json j;
  j["name"] = r.name;
  j["align"] = AlignModeName(r.align);
  j["association"] = {{"num_est", r.num_est},
                      {"num_gt", r.num_gt},
                      {"num_associated", r.num_associated},
                      {"num_unmatched", r.num_unmatched},
                      {"max_dt_s", r.max_dt_s},
                      {"max_abs_dt_s", r.max_abs_dt_s}};
  const Quat& q = r.T_gt_est.q();
  nlohmann::json matrix = nlohmann::json::array();
  const Mat4 M = r.T_gt_est.matrix();
  for (int row = 0; row < 4; ++row) matrix.push_back({M(row, 0), M(row, 1), M(row, 2), M(row, 3)});
  j["alignment"] = {{"T_gt_est_scale", r.T_gt_est.scale()},
                    {"T_gt_est_q_xyzw", {q.x(), q.y(), q.z(), q.w()}},
                    {"T_gt_est_p_m", {r.T_gt_est.p().x(), r.T_gt_est.p().y(), r.T_gt_est.p().z()}},
                    {"T_gt_est_matrix", matrix}};
  j["trajectory"] = {{"duration_s", r.duration_s}, {"gt_length_m", r.gt_length_m}};
  j["ate"] = {{"rot_deg", StatsJson(r.ate_rot_deg)}, {"trans_cm", StatsJson(r.ate_trans_cm)}};
  nlohmann::json rpe = nlohmann::json::array();
  for (const RpeSegment& seg : r.rpe) {
    rpe.push_back({{"length_m", seg.length_m},
                   {"count", seg.trans_cm.count},
                   {"trans_cm", StatsJson(seg.trans_cm)},
                   {"rot_deg", StatsJson(seg.rot_deg)},
                   {"samples",
                    {{"start_t_s", NumArray(seg.start_t_s)},
                     {"trans_cm", NumArray(seg.trans_err_cm)},
                     {"rot_deg", NumArray(seg.rot_err_deg)}}}});
  }
  j["rpe"] = rpe;
  j["nees"] = {{"available", r.nees.available()},
               {"ori", {{"mean", Num(r.nees.mean_ori)}, {"count", r.nees.count_ori}}},
               {"pos", {{"mean", Num(r.nees.mean_pos)}, {"count", r.nees.count_pos}}},
               {"skipped", r.nees.skipped}};
  nlohmann::json recall = nlohmann::json::array();
  for (const RecallPoint& p : r.recall) {
    recall.push_back({{"threshold_cm", p.threshold_cm}, {"percent", p.percent}});
  }
  j["recall"] = recall;
  j["per_pose"] = {{"t_s", NumArray(r.t_s)},
                   {"trans_cm", NumArray(r.trans_err_cm)},
                   {"rot_deg", NumArray(r.rot_err_deg)},
                   {"nees_ori", NumArray(r.nees_ori)},
                   {"nees_pos", NumArray(r.nees_pos)},
                   {"p_gt_m", VecArray(r.p_gt)},
                   {"p_est_aligned_m", VecArray(r.p_est_aligned)}};
  return j;
}

Status WriteJson(const std::string& path, const EvalReport& report) {
  std::ofstream f(path);
  if (!f) return InvalidArgumentError("cannot open '" + path + "' for writing the JSON report");
  std::string text;
  try {
    text = ToJson(report).dump(2);
  } catch (const std::exception& e) {
    return InternalError("cannot serialize the JSON report for '" + path + "': " + e.what());
  }
  f << text << "\n";
  f.close();
  if (!f) return DataLossError("error while writing the JSON report '" + path + "'");
  return Status::Ok();
}

}  // namespace nerfvins::eval
