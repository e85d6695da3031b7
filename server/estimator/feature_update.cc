#include "server/estimator/feature_update.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <algorithm>
#include <limits>
#include <unordered_map>

#include "server/estimator/measurement.h"

namespace nerfvins::estimator {

const char* JacobianModeName(JacobianMode m) {
  switch (m) {
    case JacobianMode::kCurrent:
      return "current";
    case JacobianMode::kFirstEstimates:
      return "first_estimates";
    case JacobianMode::kObservabilityConstrained:
      return "observability_constrained";
  }
  return "unknown";
}

Result<JacobianMode> ParseJacobianMode(const std::string& name) {
  for (JacobianMode m : {JacobianMode::kCurrent, JacobianMode::kFirstEstimates,
                         JacobianMode::kObservabilityConstrained}) {
    if (name == JacobianModeName(m)) return m;
  }
  return InvalidArgumentError("unknown Jacobian mode '" + name +
                              "' (current | first_estimates | observability_constrained)");
}

void EnforceGaugeNullspace(const State& state, const std::vector<const StateVariable*>& vars,
                           const LinearizationOptions& options, MatrixXd* H) {
  if (options.mode != JacobianMode::kObservabilityConstrained) return;
  const int cols = static_cast<int>(H->cols());
  Eigen::Matrix<double, Eigen::Dynamic, 4> N =
      Eigen::Matrix<double, Eigen::Dynamic, 4>::Zero(cols, 4);
  const Vec3 ez(0, 0, 1);
  int c = 0;
  bool any = false;
  for (const StateVariable* v : vars) {
    if (v->type == VarType::kClone) {
      auto it = state.clones.find(v->id);
      if (it != state.clones.end()) {
        const Clone& cl = it->second;
        N.block<3, 3>(c + 3, 0).setIdentity();
        N.block<3, 1>(c, 3) = cl.R_world_imu_fej.transpose() * ez;
        N.block<3, 1>(c + 3, 3) = -Skew(cl.p_world_imu_fej) * ez;
        any = true;
      }
    } else if (v->type == VarType::kImu) {
      N.block<3, 3>(c + 3, 0).setIdentity();
      N.block<3, 1>(c, 3) = state.imu_fej.R_world_imu.transpose() * ez;
      N.block<3, 1>(c + 3, 3) = -Skew(state.imu_fej.p_world_imu) * ez;
      N.block<3, 1>(c + 6, 3) = -Skew(state.imu_fej.v_world_imu) * ez;
      any = true;
    }
    c += v->size;
  }
  if (!any) return;
  const Eigen::Matrix4d NtN = N.transpose() * N;
  const Eigen::Matrix<double, Eigen::Dynamic, 4> HN = (*H) * N;
  H->noalias() -= HN * NtN.ldlt().solve(N.transpose());
}

Status EkfUpdateSparse(State* state, const std::vector<FeatureSystem>& systems) {
  int m = 0;
  for (const FeatureSystem& s : systems) m += static_cast<int>(s.r.size());
  if (m == 0) return Status::Ok();
  const int n = state->dim();
  const MatrixXd& P = state->P();
  MatrixXd PHt = MatrixXd::Zero(n, m);
  VectorXd r(m);
  int row = 0;
  for (const FeatureSystem& s : systems) {
    const int k = static_cast<int>(s.r.size());
    int c = 0;
    for (const StateVariable* v : s.vars) {
      PHt.middleCols(row, k).noalias() +=
          P.middleCols(v->offset, v->size) * s.H_x.middleCols(c, v->size).transpose();
      c += v->size;
    }
    r.segment(row, k) = s.r;
    row += k;
  }
  MatrixXd S = MatrixXd::Identity(m, m);
  row = 0;
  for (const FeatureSystem& s : systems) {
    const int k = static_cast<int>(s.r.size());
    int c = 0;
    for (const StateVariable* v : s.vars) {
      S.middleRows(row, k).noalias() +=
          s.H_x.middleCols(c, v->size) * PHt.middleRows(v->offset, v->size);
      c += v->size;
    }
    row += k;
  }
  if (!PHt.allFinite() || !r.allFinite()) return InternalError("sparse update: non-finite system");
  return state->ApplyUpdate(PHt, S, r);
}

SE3d CloneCameraPose(const State& state, const Clone& clone) {
  const Mat3 R_wc = clone.R_world_imu * state.R_imu_cam;
  const Vec3 p_wc = clone.R_world_imu * state.p_imu_cam + clone.p_world_imu;
  return SE3d(R_wc, p_wc);
}

std::vector<TriangulationView> TriangulationViewsOf(const State& state, const FeatureTrack& track,
                                                    const std::vector<FixedPoseObservation>& fixed,
                                                    const Vec2& sigma, const Vec2& drift_sigma) {
  std::vector<TriangulationView> views;
  int n = 0;
  for (const FeatureObservation& o : track.observations) n += state.clones.count(o.t_ns) ? 1 : 0;
  // With drift, the average variance along the track: sigma^2 + drift^2 (n - 1) / 2.
  const double k = 0.5 * std::max(0, n - 1);
  const Vec2 eff(std::sqrt(sigma.x() * sigma.x() + k * drift_sigma.x() * drift_sigma.x()),
                 std::sqrt(sigma.y() * sigma.y() + k * drift_sigma.y() * drift_sigma.y()));
  const Mat2 Wc = Vec2(1.0 / eff.x(), 1.0 / eff.y()).asDiagonal();
  for (const FeatureObservation& o : track.observations) {
    auto it = state.clones.find(o.t_ns);
    if (it == state.clones.end()) continue;
    TriangulationView v;
    v.T_world_cam = CloneCameraPose(state, it->second);
    v.z = o.xy;
    v.W = Wc;
    views.push_back(v);
  }
  for (const FixedPoseObservation& f : fixed) {
    TriangulationView v;
    v.T_world_cam = f.T_world_cam;
    v.z = f.z;
    if (!WhiteningOf(f.cov, &v.W)) continue;
    views.push_back(v);
  }
  return views;
}

std::vector<VarKey> KeysOf(const std::vector<const StateVariable*>& vars) {
  std::vector<VarKey> keys;
  keys.reserve(vars.size());
  for (const StateVariable* v : vars) keys.emplace_back(v->type, v->id);
  return keys;
}

bool ResolveKeys(const State& state, const std::vector<VarKey>& keys,
                 std::vector<const StateVariable*>* vars) {
  vars->clear();
  for (const VarKey& k : keys) {
    const StateVariable* v = state.Find(k.first, k.second);
    if (!v) return false;
    vars->push_back(v);
  }
  return true;
}

bool WhiteningOf(const Mat2& cov, Mat2* W) {
  Eigen::LLT<Mat2> llt(0.5 * (cov + cov.transpose()));
  if (llt.info() != Eigen::Success || !(cov(0, 0) > 0) || !(cov(1, 1) > 0)) return false;
  const Mat2 L = llt.matrixL();
  *W = L.inverse();
  return W->allFinite();
}

Status BuildPointSystem(const State& state, const std::vector<FeatureObservation>& obs,
                        const std::vector<FixedPoseObservation>& fixed, const Vec3& p_world,
                        const LinearizationOptions& options, FeatureSystem* out) {
  out->vars.clear();
  std::vector<const StateVariable*> clone_vars;
  std::vector<const Clone*> clones;
  std::vector<const FeatureObservation*> used;
  for (const FeatureObservation& o : obs) {
    auto it = state.clones.find(o.t_ns);
    if (it == state.clones.end()) continue;
    const StateVariable* v = state.Find(VarType::kClone, o.t_ns);
    if (!v) continue;
    clone_vars.push_back(v);
    clones.push_back(&it->second);
    used.push_back(&o);
  }
  const StateVariable* ext = state.Find(VarType::kExtrinsic);
  const int nc = static_cast<int>(used.size());
  const int nf = static_cast<int>(fixed.size());
  const int rows = 2 * (nc + nf);
  int cols = 6 * nc + (ext && nc > 0 ? 6 : 0);
  out->vars = clone_vars;
  if (ext && nc > 0) out->vars.push_back(ext);
  out->H_x = MatrixXd::Zero(rows, cols);
  out->H_f = MatrixXd::Zero(rows, 3);
  out->r = VectorXd::Zero(rows);
  out->num_clone_rows = 2 * nc;
  out->num_fixed_rows = 2 * nf;
  const Mat2 Wc = Vec2(1.0 / options.sigma.x(), 1.0 / options.sigma.y()).asDiagonal();
  const bool white_only = !(options.drift_sigma.x() > 0 || options.drift_sigma.y() > 0);
  // Linearization point of the feature for the clone rows. With FEJ the
  // clones are linearized at their first estimates, which can differ from
  // the current ones by a common correction (cm); the triangulated point
  // lives in the frame of the current estimates, so it is carried along with
  // the newest observing clone: p_lin = T_fej_a T_cur_a^-1 p_world. This keeps
  // the point-to-clone geometry of the Jacobians right (and H_x N + H_f N_f = 0
  // for the gauge directions holds for any p_lin used consistently).
  Vec3 p_lin_world = p_world;
  if (options.fej() && nc > 0) {
    const Clone& a = *clones.back();
    p_lin_world = a.R_world_imu_fej * (a.R_world_imu.transpose() * (p_world - a.p_world_imu)) +
                  a.p_world_imu_fej;
  }
  for (int k = 0; k < nc; ++k) {
    const Clone& c = *clones[k];
    // Residual at the current estimate.
    const Vec3 p_cam =
        PointInCamera(c.R_world_imu, c.p_world_imu, state.R_imu_cam, state.p_imu_cam, p_world);
    Vec2 h;
    if (!ProjectNormalized(p_cam, &h)) {
      return FailedPreconditionError("point behind clone " + std::to_string(c.t_cam_ns));
    }
    // Jacobians at the first estimates.
    const Mat3& R_lin = options.fej() ? c.R_world_imu_fej : c.R_world_imu;
    const Vec3& p_lin = options.fej() ? c.p_world_imu_fej : c.p_world_imu;
    const Mat3& Ric_lin = options.fej() ? state.R_imu_cam_fej : state.R_imu_cam;
    const Vec3& pic_lin = options.fej() ? state.p_imu_cam_fej : state.p_imu_cam;
    PointInCameraJacobians J;
    const Vec3 p_cam_lin = PointInCamera(R_lin, p_lin, Ric_lin, pic_lin, p_lin_world, &J);
    Vec2 h_lin;
    Mat23 dpi;
    if (!ProjectNormalized(p_cam_lin, &h_lin, &dpi)) {
      return FailedPreconditionError("point behind clone " + std::to_string(c.t_cam_ns) +
                                     " (first estimate)");
    }
    const Mat23 WJ = white_only ? Mat23(Wc * dpi) : dpi;
    out->r.segment<2>(2 * k) = white_only ? Vec2(Wc * (used[k]->xy - h)) : Vec2(used[k]->xy - h);
    out->H_x.block<2, 3>(2 * k, 6 * k) = WJ * J.d_theta;
    out->H_x.block<2, 3>(2 * k, 6 * k + 3) = WJ * J.d_p;
    out->H_f.block<2, 3>(2 * k, 0) = WJ * J.d_pworld;
    if (ext) {
      out->H_x.block<2, 3>(2 * k, 6 * nc) = WJ * J.d_theta_c;
      out->H_x.block<2, 3>(2 * k, 6 * nc + 3) = WJ * J.d_p_c;
    }
  }
  if (!white_only && nc > 0) {
    // Random-walk track noise: per axis, cov(e_i, e_j) = s^2 d_ij + q min(i, j)
    // over the track's observations i, j = 0..nc-1 (feature_update.h); whiten
    // the axis' rows with the inverse Cholesky factor of that covariance.
    const int cols_x = static_cast<int>(out->H_x.cols());
    for (int a = 0; a < 2; ++a) {
      MatrixXd C(nc, nc);
      const double s2 = options.sigma[a] * options.sigma[a];
      const double q = options.drift_sigma[a] * options.drift_sigma[a];
      for (int i = 0; i < nc; ++i)
        for (int j = 0; j < nc; ++j) C(i, j) = (i == j ? s2 : 0.0) + q * std::min(i, j);
      Eigen::LLT<MatrixXd> llt(C);
      if (llt.info() != Eigen::Success)
        return InternalError("track noise covariance not positive definite");
      MatrixXd block(nc, cols_x + 4);
      for (int k = 0; k < nc; ++k) {
        block.row(k).head(cols_x) = out->H_x.row(2 * k + a);
        block.row(k).segment<3>(cols_x) = out->H_f.row(2 * k + a);
        block(k, cols_x + 3) = out->r[2 * k + a];
      }
      llt.matrixL().solveInPlace(block);
      for (int k = 0; k < nc; ++k) {
        out->H_x.row(2 * k + a) = block.row(k).head(cols_x);
        out->H_f.row(2 * k + a) = block.row(k).segment<3>(cols_x);
        out->r[2 * k + a] = block(k, cols_x + 3);
      }
    }
  }
  for (int j = 0; j < nf; ++j) {
    const FixedPoseObservation& f = fixed[j];
    const Mat3 R_rw = f.T_world_cam.R().transpose();
    const Vec3 p_r = R_rw * (p_world - f.T_world_cam.p());
    Vec2 h;
    Mat23 dpi;
    if (!ProjectNormalized(p_r, &h, &dpi)) {
      return FailedPreconditionError("point behind fixed-pose view " + std::to_string(j));
    }
    Mat2 W;
    if (!WhiteningOf(f.cov, &W)) {
      return InvalidArgumentError("fixed-pose observation " + std::to_string(j) +
                                  ": covariance is not positive definite");
    }
    const int row = 2 * (nc + j);
    out->r.segment<2>(row) = W * (f.z - h);
    out->H_f.block<2, 3>(row, 0) = W * dpi * R_rw;
  }
  return Status::Ok();
}

void NullspaceProject(MatrixXd* H_f, MatrixXd* H_x, VectorXd* r) {
  const int m = static_cast<int>(H_f->rows());
  const int k = static_cast<int>(H_f->cols());
  Eigen::HouseholderQR<MatrixXd> qr(*H_f);
  // Apply Q^T to [H_x r]; the rows below k are the nullspace part.
  H_x->applyOnTheLeft(qr.householderQ().transpose());
  r->applyOnTheLeft(qr.householderQ().transpose());
  const MatrixXd Ho = H_x->bottomRows(m - k);
  const VectorXd ro = r->tail(m - k);
  *H_x = Ho;
  *r = ro;
}

void CompressMeasurements(MatrixXd* H, VectorXd* r) {
  const int m = static_cast<int>(H->rows());
  const int n = static_cast<int>(H->cols());
  if (m <= n) return;
  Eigen::HouseholderQR<MatrixXd> qr(*H);
  r->applyOnTheLeft(qr.householderQ().transpose());
  MatrixXd T = qr.matrixQR().topRows(n).triangularView<Eigen::Upper>();
  const VectorXd rc = r->head(n);
  *H = T;
  *r = rc;
}

double WhitenedMahalanobis(const State& state, const std::vector<const StateVariable*>& vars,
                           const MatrixXd& H, const VectorXd& r) {
  MatrixXd S = state.ProjectCovariance(vars, H);
  S.diagonal().array() += 1.0;
  Eigen::LLT<MatrixXd> llt(S);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return r.dot(llt.solve(r));
}

StackedSystem StackSystems(const std::vector<FeatureSystem>& systems) {
  StackedSystem out;
  std::unordered_map<const StateVariable*, int> col;
  int cols = 0, rows = 0;
  for (const FeatureSystem& s : systems) {
    rows += static_cast<int>(s.H_x.rows());
    for (const StateVariable* v : s.vars) {
      if (col.count(v)) continue;
      col[v] = -1;
      out.vars.push_back(v);
    }
  }
  // Order the union by state offset (deterministic, cache friendly).
  std::sort(out.vars.begin(), out.vars.end(),
            [](const StateVariable* a, const StateVariable* b) { return a->offset < b->offset; });
  for (const StateVariable* v : out.vars) {
    col[v] = cols;
    cols += v->size;
  }
  out.H = MatrixXd::Zero(rows, cols);
  out.r.resize(rows);
  int row = 0;
  for (const FeatureSystem& s : systems) {
    const int m = static_cast<int>(s.H_x.rows());
    int c = 0;
    for (const StateVariable* v : s.vars) {
      out.H.block(row, col[v], m, v->size) = s.H_x.middleCols(c, v->size);
      c += v->size;
    }
    out.r.segment(row, m) = s.r;
    row += m;
  }
  return out;
}

}  // namespace nerfvins::estimator
