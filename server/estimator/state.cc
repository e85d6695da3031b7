#include "server/estimator/state.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <sstream>

namespace nerfvins::estimator {

const char* VarTypeName(VarType type) {
  switch (type) {
    case VarType::kImu:
      return "imu";
    case VarType::kClone:
      return "clone";
    case VarType::kSlamFeature:
      return "slam_feature";
    case VarType::kExtrinsic:
      return "extrinsic";
    case VarType::kTimeOffset:
      return "time_offset";
  }
  return "unknown";
}

const StateVariable* State::Find(VarType type, int64_t id) const {
  for (const StateVariable& v : vars_) {
    if (v.type == type && v.id == id) return &v;
  }
  return nullptr;
}

Status State::Reset(const ImuState& imu_state, double t, const Mat15& P_imu,
                    bool calibrate_extrinsics, const Mat6& P_extrinsic, bool calibrate_time_offset,
                    double var_time_offset) {
  if (!P_imu.allFinite()) return InvalidArgumentError("initial IMU covariance is not finite");
  imu = imu_state;
  imu_fej = imu_state;
  t_imu_s = t;
  clones.clear();
  slam.clear();
  R_imu_cam_fej = R_imu_cam;
  p_imu_cam_fej = p_imu_cam;
  vars_.clear();
  vars_.push_back({VarType::kImu, 0, 0, 15});
  int n = 15;
  if (calibrate_extrinsics) {
    vars_.push_back({VarType::kExtrinsic, 0, n, 6});
    n += 6;
  }
  if (calibrate_time_offset) {
    vars_.push_back({VarType::kTimeOffset, 0, n, 1});
    n += 1;
  }
  P_ = MatrixXd::Zero(n, n);
  P_.topLeftCorner<15, 15>() = 0.5 * (P_imu + P_imu.transpose());
  int off = 15;
  if (calibrate_extrinsics) {
    P_.block<6, 6>(off, off) = 0.5 * (P_extrinsic + P_extrinsic.transpose());
    off += 6;
  }
  if (calibrate_time_offset) P_(off, off) = var_time_offset;
  return Status::Ok();
}

Status State::CheckJacobians(const std::vector<VarJacobian>& J, int rows,
                             std::vector<const StateVariable*>* vars) const {
  vars->clear();
  for (const VarJacobian& j : J) {
    const StateVariable* v = Find(j.type, j.id);
    if (!v) {
      return InternalError(std::string("state: Jacobian on unknown variable ") +
                           VarTypeName(j.type) + " " + std::to_string(j.id));
    }
    if (j.J.rows() != rows || j.J.cols() != v->size) {
      std::ostringstream os;
      os << "state: Jacobian on " << VarTypeName(j.type) << " " << j.id << " is " << j.J.rows()
         << "x" << j.J.cols() << ", expected " << rows << "x" << v->size;
      return InternalError(os.str());
    }
    vars->push_back(v);
  }
  return Status::Ok();
}

Status State::AddVariable(VarType type, int64_t id, int size, const std::vector<VarJacobian>& J,
                          const MatrixXd& Q) {
  if (Find(type, id)) {
    return InternalError(std::string("state: variable ") + VarTypeName(type) + " " +
                         std::to_string(id) + " already exists");
  }
  if (Q.rows() != size || Q.cols() != size) return InternalError("state: AddVariable Q size");
  std::vector<const StateVariable*> vs;
  NV_RETURN_IF_ERROR(CheckJacobians(J, size, &vs));
  const int n = dim();
  // Rows of the new block: sum_i J_i P_i,all.
  MatrixXd rows = MatrixXd::Zero(size, n);
  for (size_t i = 0; i < J.size(); ++i)
    rows.noalias() += J[i].J * P_.middleRows(vs[i]->offset, vs[i]->size);
  MatrixXd Pnn = Q;
  for (size_t i = 0; i < J.size(); ++i)
    Pnn.noalias() += rows.middleCols(vs[i]->offset, vs[i]->size) * J[i].J.transpose();
  Pnn = 0.5 * (Pnn + Pnn.transpose()).eval();
  MatrixXd Pn(n + size, n + size);
  Pn.topLeftCorner(n, n) = P_;
  Pn.bottomLeftCorner(size, n) = rows;
  Pn.topRightCorner(n, size) = rows.transpose();
  Pn.bottomRightCorner(size, size) = Pnn;
  P_.swap(Pn);
  vars_.push_back({type, id, n, size});
  return Status::Ok();
}

Status State::AddVariables(const std::vector<NewVariable>& nv) {
  if (nv.empty()) return Status::Ok();
  if (nv.size() == 1) return AddVariable(nv[0].type, nv[0].id, nv[0].size, nv[0].J, nv[0].Q);
  const int n = dim();
  int total = 0;
  std::vector<std::vector<const StateVariable*>> vs(nv.size());
  std::vector<MatrixXd> rows(nv.size());
  for (size_t i = 0; i < nv.size(); ++i) {
    const NewVariable& v = nv[i];
    if (Find(v.type, v.id)) {
      return InternalError(std::string("state: variable ") + VarTypeName(v.type) + " " +
                           std::to_string(v.id) + " already exists");
    }
    for (size_t j = 0; j < i; ++j)
      if (nv[j].type == v.type && nv[j].id == v.id)
        return InternalError("state: duplicate new variable");
    if (v.Q.rows() != v.size || v.Q.cols() != v.size)
      return InternalError("state: AddVariables Q size");
    NV_RETURN_IF_ERROR(CheckJacobians(v.J, v.size, &vs[i]));
    rows[i] = MatrixXd::Zero(v.size, n);
    for (size_t k = 0; k < v.J.size(); ++k)
      rows[i].noalias() += v.J[k].J * P_.middleRows(vs[i][k]->offset, vs[i][k]->size);
    total += v.size;
  }
  MatrixXd Pn(n + total, n + total);
  Pn.topLeftCorner(n, n) = P_;
  int oi = n;
  for (size_t i = 0; i < nv.size(); ++i) {
    Pn.block(oi, 0, nv[i].size, n) = rows[i];
    Pn.block(0, oi, n, nv[i].size) = rows[i].transpose();
    int oj = n;
    for (size_t j = 0; j <= i; ++j) {
      MatrixXd C = MatrixXd::Zero(nv[i].size, nv[j].size);
      for (size_t k = 0; k < nv[j].J.size(); ++k)
        C.noalias() +=
            rows[i].middleCols(vs[j][k]->offset, vs[j][k]->size) * nv[j].J[k].J.transpose();
      if (i == j) C = 0.5 * (C + C.transpose()).eval() + nv[i].Q;
      Pn.block(oi, oj, nv[i].size, nv[j].size) = C;
      Pn.block(oj, oi, nv[j].size, nv[i].size) = C.transpose();
      oj += nv[j].size;
    }
    oi += nv[i].size;
  }
  P_.swap(Pn);
  int off = n;
  for (const NewVariable& v : nv) {
    vars_.push_back({v.type, v.id, off, v.size});
    off += v.size;
  }
  return Status::Ok();
}

Status State::RemoveVariables(const std::vector<std::pair<VarType, int64_t>>& keys) {
  if (keys.empty()) return Status::Ok();
  if (keys.size() == 1) return RemoveVariable(keys[0].first, keys[0].second);
  std::vector<char> drop(vars_.size(), 0);
  for (const auto& [type, id] : keys) {
    const StateVariable* v = Find(type, id);
    if (!v) {
      return InternalError(std::string("state: cannot remove absent ") + VarTypeName(type) + " " +
                           std::to_string(id));
    }
    if (v->type == VarType::kImu) return InternalError("state: the IMU block cannot be removed");
    drop[v - vars_.data()] = 1;
  }
  std::vector<int> keep;
  keep.reserve(dim());
  std::vector<StateVariable> kept;
  for (size_t i = 0; i < vars_.size(); ++i) {
    if (drop[i]) continue;
    for (int k = 0; k < vars_[i].size; ++k) keep.push_back(vars_[i].offset + k);
    kept.push_back(vars_[i]);
  }
  MatrixXd Pn = P_(keep, keep);
  P_.swap(Pn);
  vars_.swap(kept);
  RebuildOffsets();
  return Status::Ok();
}

void State::RebuildOffsets() {
  int off = 0;
  for (StateVariable& v : vars_) {
    v.offset = off;
    off += v.size;
  }
}

Status State::RemoveVariable(VarType type, int64_t id) {
  const StateVariable* v = Find(type, id);
  if (!v) {
    return InternalError(std::string("state: cannot remove absent ") + VarTypeName(type) + " " +
                         std::to_string(id));
  }
  if (v->type == VarType::kImu) return InternalError("state: the IMU block cannot be removed");
  const int off = v->offset, sz = v->size, n = dim();
  const int tail = n - off - sz;
  MatrixXd Pn(n - sz, n - sz);
  Pn.topLeftCorner(off, off) = P_.topLeftCorner(off, off);
  Pn.topRightCorner(off, tail) = P_.topRightCorner(off, tail);
  Pn.bottomLeftCorner(tail, off) = P_.bottomLeftCorner(tail, off);
  Pn.bottomRightCorner(tail, tail) = P_.bottomRightCorner(tail, tail);
  P_.swap(Pn);
  vars_.erase(vars_.begin() + (v - vars_.data()));
  RebuildOffsets();
  return Status::Ok();
}

Status State::TransformVariable(VarType type, int64_t id, const std::vector<VarJacobian>& J) {
  const StateVariable* target = Find(type, id);
  if (!target) return InternalError("state: TransformVariable on an absent variable");
  const int size = target->size, off = target->offset;
  std::vector<const StateVariable*> vs;
  NV_RETURN_IF_ERROR(CheckJacobians(J, size, &vs));
  MatrixXd rows = MatrixXd::Zero(size, dim());
  for (size_t i = 0; i < J.size(); ++i)
    rows.noalias() += J[i].J * P_.middleRows(vs[i]->offset, vs[i]->size);
  MatrixXd Pvv = MatrixXd::Zero(size, size);
  for (size_t i = 0; i < J.size(); ++i)
    Pvv.noalias() += rows.middleCols(vs[i]->offset, vs[i]->size) * J[i].J.transpose();
  rows.middleCols(off, size) = 0.5 * (Pvv + Pvv.transpose());
  P_.middleRows(off, size) = rows;
  P_.middleCols(off, size) = rows.transpose();
  return Status::Ok();
}

void State::Boxplus(const VectorXd& dx) {
  for (const StateVariable& v : vars_) {
    const auto d = dx.segment(v.offset, v.size);
    switch (v.type) {
      case VarType::kImu:
        imu.R_world_imu = Reorthonormalize(imu.R_world_imu * ExpSO3(d.segment<3>(0)));
        imu.p_world_imu += d.segment<3>(3);
        imu.v_world_imu += d.segment<3>(6);
        imu.bias_gyro += d.segment<3>(9);
        imu.bias_accel += d.segment<3>(12);
        break;
      case VarType::kClone: {
        auto it = clones.find(v.id);
        if (it == clones.end()) break;
        it->second.R_world_imu = Reorthonormalize(it->second.R_world_imu * ExpSO3(d.segment<3>(0)));
        it->second.p_world_imu += d.segment<3>(3);
        break;
      }
      case VarType::kSlamFeature: {
        auto it = slam.find(static_cast<FeatureId>(v.id));
        if (it == slam.end()) break;
        it->second.f += d.segment<3>(0);
        break;
      }
      case VarType::kExtrinsic:
        R_imu_cam = Reorthonormalize(R_imu_cam * ExpSO3(d.segment<3>(0)));
        p_imu_cam += d.segment<3>(3);
        break;
      case VarType::kTimeOffset:
        time_offset_s += d[0];
        break;
    }
  }
}

MatrixXd State::ProjectCovariance(const std::vector<const StateVariable*>& vars,
                                  const MatrixXd& H) const {
  const MatrixXd Psub = MarginalCovariance(vars);
  MatrixXd S = H * Psub.selfadjointView<Eigen::Lower>() * H.transpose();
  return 0.5 * (S + S.transpose());
}

MatrixXd State::MarginalCovariance(const std::vector<const StateVariable*>& vars) const {
  int n = 0;
  for (const StateVariable* v : vars) n += v->size;
  MatrixXd C(n, n);
  int ri = 0;
  for (const StateVariable* vi : vars) {
    int cj = 0;
    for (const StateVariable* vj : vars) {
      C.block(ri, cj, vi->size, vj->size) = P_.block(vi->offset, vj->offset, vi->size, vj->size);
      cj += vj->size;
    }
    ri += vi->size;
  }
  return C;
}

Status State::EkfUpdate(const std::vector<const StateVariable*>& vars, const MatrixXd& H,
                        const VectorXd& r, const MatrixXd& R) {
  const int m = static_cast<int>(H.rows());
  const int n = dim();
  if (m == 0) return Status::Ok();
  int cols = 0;
  for (const StateVariable* v : vars) cols += v->size;
  if (cols != H.cols() || r.size() != m || R.rows() != m || R.cols() != m) {
    return InternalError("state: EkfUpdate size mismatch");
  }
  if (!H.allFinite() || !r.allFinite() || !R.allFinite()) {
    return InternalError("state: EkfUpdate with non-finite H, r or R");
  }
  // P H^T from the involved columns only (gathered once).
  MatrixXd Pcols(n, cols);
  int c = 0;
  for (const StateVariable* v : vars) {
    Pcols.middleCols(c, v->size) = P_.middleCols(v->offset, v->size);
    c += v->size;
  }
  MatrixXd PHt = Pcols * H.transpose();
  MatrixXd PHt_sub(cols, m);
  c = 0;
  for (const StateVariable* v : vars) {
    PHt_sub.middleRows(c, v->size) = PHt.middleRows(v->offset, v->size);
    c += v->size;
  }
  MatrixXd S = R;
  S.noalias() += H * PHt_sub;
  return ApplyUpdate(PHt, S, r);
}

Status State::ApplyUpdate(const MatrixXd& PHt, const MatrixXd& S_in, const VectorXd& r) {
  const int n = dim();
  const MatrixXd S = 0.5 * (S_in + S_in.transpose());
  Eigen::LLT<MatrixXd> llt(S);
  if (llt.info() != Eigen::Success)
    return InternalError("state: innovation covariance not positive definite");
  // W = L^-1 (P H^T)^T  (m x n);  dx = W^T L^-1 r;  P -= W^T W.
  MatrixXd W = PHt.transpose();
  llt.matrixL().solveInPlace(W);
  VectorXd y = r;
  llt.matrixL().solveInPlace(y);
  const VectorXd dx = W.transpose() * y;
  // Check the new diagonal before touching P (the state is unchanged on failure).
  const VectorXd new_diag = P_.diagonal() - W.colwise().squaredNorm().transpose();
  for (int i = 0; i < n; ++i) {
    if (!(new_diag[i] > 0.0) || !std::isfinite(new_diag[i])) {
      return InternalError("state: EKF update would make the variance at index " +
                           std::to_string(i) + " non-positive");
    }
  }
  if (!dx.allFinite()) return InternalError("state: EKF correction is not finite");
  P_.selfadjointView<Eigen::Lower>().rankUpdate(W.transpose(), -1.0);
  P_.triangularView<Eigen::StrictlyUpper>() = P_.transpose();
  Boxplus(dx);
  return Status::Ok();
}

Status State::EkfUpdateIsotropic(const std::vector<const StateVariable*>& vars, const MatrixXd& H,
                                 const VectorXd& r, double sigma) {
  return EkfUpdate(vars, H, r, sigma * sigma * MatrixXd::Identity(H.rows(), H.rows()));
}

bool State::IsFinite() const {
  if (!P_.allFinite()) return false;
  for (int i = 0; i < dim(); ++i)
    if (!(P_(i, i) > 0)) return false;
  if (!imu.R_world_imu.allFinite() || !imu.p_world_imu.allFinite() ||
      !imu.v_world_imu.allFinite() || !imu.bias_gyro.allFinite() || !imu.bias_accel.allFinite())
    return false;
  for (const auto& [t, c] : clones)
    if (!c.R_world_imu.allFinite() || !c.p_world_imu.allFinite()) return false;
  for (const auto& [id, f] : slam)
    if (!f.f.allFinite()) return false;
  return std::isfinite(time_offset_s) && R_imu_cam.allFinite() && p_imu_cam.allFinite();
}

}  // namespace nerfvins::estimator
