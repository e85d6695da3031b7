#include "server/estimator/slam_features.h"

#include <Eigen/QR>
#include <cmath>
#include <sstream>

#include "server/estimator/measurement.h"

namespace nerfvins::estimator {

Status SlamOptions::Validate(const std::string& prefix) const {
  auto err = [&](const std::string& field, const std::string& rule, double v) {
    std::ostringstream os;
    os << prefix << "." << field << " must be " << rule << ", got " << v;
    return InvalidArgumentError(os.str());
  };
  // Upper bounds: session overrides come from clients (issue 17). Every SLAM
  // feature adds 3 state entries: the covariance grows with their square and
  // an update with their cube.
  if (max_features < 0 || max_features > kMaxSlamFeatures)
    return err("max_features", "in [0, " + std::to_string(kMaxSlamFeatures) + "]", max_features);
  if (!(pixel_sigma > 0 && pixel_sigma <= 1000))
    return err("pixel_sigma", "in (0, 1000]", pixel_sigma);
  if (!(chi2_multiplier > 0 && chi2_multiplier <= 1e6))
    return err("chi2_multiplier", "in (0, 1e6]", chi2_multiplier);
  if (!(pixel_drift_sigma >= 0 && pixel_drift_sigma <= 1000))
    return err("pixel_drift_sigma", "in [0, 1000]", pixel_drift_sigma);
  return Status::Ok();
}

void SlamFeatures::AddDriftNoise(State* state, const Vec2& focal) const {
  if (!(options_.pixel_drift_sigma > 0)) return;
  // The anchored bearing (alpha, beta) = (x/z, y/z) of the anchor camera is
  // a normalized image coordinate: a drift of d px in the current image is
  // about d / f in it (exact up to the rotation between the two views).
  const double qa = std::pow(options_.pixel_drift_sigma / focal.x(), 2);
  const double qb = std::pow(options_.pixel_drift_sigma / focal.y(), 2);
  MatrixXd& P = state->mutable_P();
  for (const auto& [id, f] : state->slam) {
    const StateVariable* v = state->Find(VarType::kSlamFeature, static_cast<int64_t>(id));
    if (!v) continue;
    P(v->offset, v->offset) += qa;
    P(v->offset + 1, v->offset + 1) += qb;
  }
}

Vec3 SlamFeatures::WorldPoint(const State& state, const SlamFeature& f, bool fej) {
  const Clone& a = state.clones.at(f.anchor_t_ns);
  return AnchoredToWorld(fej ? f.f_fej : f.f, fej ? a.R_world_imu_fej : a.R_world_imu,
                         fej ? a.p_world_imu_fej : a.p_world_imu, state.R_imu_cam, state.p_imu_cam);
}

namespace {

// Jacobian pieces of p_world(f, anchor, extrinsics) at the linearization point.
struct AnchorLin {
  Vec3 p_world;
  AnchoredJacobians J;
};

AnchorLin LinearizeAnchor(const State& state, const Clone& a, const Vec3& f, bool fej) {
  AnchorLin out;
  out.p_world = AnchoredToWorld(f, fej ? a.R_world_imu_fej : a.R_world_imu,
                                fej ? a.p_world_imu_fej : a.p_world_imu,
                                fej ? state.R_imu_cam_fej : state.R_imu_cam,
                                fej ? state.p_imu_cam_fej : state.p_imu_cam, &out.J);
  return out;
}

}  // namespace

// The feature value in the Jacobians is the current estimate: an anchored
// feature is invariant to the global gauge (position, yaw), so observability
// only needs the clones at their first estimates (FEJ), and the current f is
// the better linearization point for the depth.
bool SlamFeatures::BuildObservation(const State& state, const SlamFeature& f, int64_t t_ns,
                                    const Vec2& z, FeatureSystem* sys) const {
  auto ik = state.clones.find(t_ns);
  auto ia = state.clones.find(f.anchor_t_ns);
  if (ik == state.clones.end() || ia == state.clones.end()) return false;
  const Clone& ck = ik->second;
  const Clone& ca = ia->second;
  const StateVariable* vk = state.Find(VarType::kClone, t_ns);
  const StateVariable* va = state.Find(VarType::kClone, f.anchor_t_ns);
  const StateVariable* vf = state.Find(VarType::kSlamFeature, static_cast<int64_t>(f.id));
  const StateVariable* ve = state.Find(VarType::kExtrinsic);
  if (!vk || !va) return false;
  // Residual at the current estimate.
  const Vec3 p_w =
      AnchoredToWorld(f.f, ca.R_world_imu, ca.p_world_imu, state.R_imu_cam, state.p_imu_cam);
  const Vec3 p_c =
      PointInCamera(ck.R_world_imu, ck.p_world_imu, state.R_imu_cam, state.p_imu_cam, p_w);
  Vec2 h;
  if (!ProjectNormalized(p_c, &h)) return false;
  // Jacobians.
  const bool fej = lin_.fej();
  const AnchorLin al = LinearizeAnchor(state, ca, f.f, fej);
  PointInCameraJacobians Jk;
  const Vec3 p_c_lin = PointInCamera(fej ? ck.R_world_imu_fej : ck.R_world_imu,
                                     fej ? ck.p_world_imu_fej : ck.p_world_imu,
                                     fej ? state.R_imu_cam_fej : state.R_imu_cam,
                                     fej ? state.p_imu_cam_fej : state.p_imu_cam, al.p_world, &Jk);
  Vec2 h_lin;
  Mat23 dpi;
  if (!ProjectNormalized(p_c_lin, &h_lin, &dpi)) return false;
  const Mat2 W = Vec2(1.0 / lin_.sigma.x(), 1.0 / lin_.sigma.y()).asDiagonal();
  const Mat23 M = W * dpi;
  const Mat23 Mw = M * Jk.d_pworld;  // d res / d p_world

  sys->vars.clear();
  const bool same = (vk == va);
  int cols = 6 + (same ? 0 : 6) + (ve ? 6 : 0) + (vf ? 3 : 0);
  sys->H_x = MatrixXd::Zero(2, cols);
  sys->H_f = Mw * al.J.d_f;
  sys->r = W * (z - h);
  sys->num_clone_rows = 2;
  sys->num_fixed_rows = 0;
  int c = 0;
  sys->vars.push_back(vk);
  sys->H_x.block<2, 3>(0, 0) = M * Jk.d_theta;
  sys->H_x.block<2, 3>(0, 3) = M * Jk.d_p;
  int ca_col = 0;
  c = 6;
  if (!same) {
    sys->vars.push_back(va);
    ca_col = c;
    c += 6;
  }
  sys->H_x.block<2, 3>(0, ca_col) += Mw * al.J.d_theta_a;
  sys->H_x.block<2, 3>(0, ca_col + 3) += Mw * al.J.d_p_a;
  if (ve) {
    sys->vars.push_back(ve);
    sys->H_x.block<2, 3>(0, c) = M * Jk.d_theta_c + Mw * al.J.d_theta_c;
    sys->H_x.block<2, 3>(0, c + 3) = M * Jk.d_p_c + Mw * al.J.d_p_c;
    c += 6;
  }
  if (vf) {
    sys->vars.push_back(vf);
    sys->H_x.block<2, 3>(0, c) = sys->H_f;
  }
  EnforceGaugeNullspace(state, sys->vars, lin_, &sys->H_x);
  return true;
}

bool SlamFeatures::BuildFixedObservation(const State& state, const SlamFeature& f,
                                         const FixedPoseObservation& o, FeatureSystem* sys) const {
  auto ia = state.clones.find(f.anchor_t_ns);
  if (ia == state.clones.end()) return false;
  const StateVariable* va = state.Find(VarType::kClone, f.anchor_t_ns);
  const StateVariable* vf = state.Find(VarType::kSlamFeature, static_cast<int64_t>(f.id));
  const StateVariable* ve = state.Find(VarType::kExtrinsic);
  if (!va) return false;
  const Clone& ca = ia->second;
  const Mat3 R_rw = o.T_world_cam.R().transpose();
  const Vec3 p_w =
      AnchoredToWorld(f.f, ca.R_world_imu, ca.p_world_imu, state.R_imu_cam, state.p_imu_cam);
  Vec2 h;
  if (!ProjectNormalized(R_rw * (p_w - o.T_world_cam.p()), &h)) return false;
  const AnchorLin al = LinearizeAnchor(state, ca, f.f, lin_.fej());
  Vec2 h_lin;
  Mat23 dpi;
  if (!ProjectNormalized(R_rw * (al.p_world - o.T_world_cam.p()), &h_lin, &dpi)) return false;
  Mat2 W;
  if (!WhiteningOf(o.cov, &W)) return false;
  const Mat23 Mw = W * dpi * R_rw;
  sys->vars.clear();
  const int cols = 6 + (ve ? 6 : 0) + (vf ? 3 : 0);
  sys->H_x = MatrixXd::Zero(2, cols);
  sys->H_f = Mw * al.J.d_f;
  sys->r = W * (o.z - h);
  sys->num_clone_rows = 0;
  sys->num_fixed_rows = 2;
  sys->vars.push_back(va);
  sys->H_x.block<2, 3>(0, 0) = Mw * al.J.d_theta_a;
  sys->H_x.block<2, 3>(0, 3) = Mw * al.J.d_p_a;
  int c = 6;
  if (ve) {
    sys->vars.push_back(ve);
    sys->H_x.block<2, 3>(0, c) = Mw * al.J.d_theta_c;
    sys->H_x.block<2, 3>(0, c + 3) = Mw * al.J.d_p_c;
    c += 6;
  }
  if (vf) {
    sys->vars.push_back(vf);
    sys->H_x.block<2, 3>(0, c) = sys->H_f;
  }
  return true;
}

Status SlamFeatures::Initialize(State* state, const std::vector<FeatureTrack>& candidates,
                                const FixedObservationMap* fixed,
                                std::vector<FeatureId>* initialized, SlamStats* stats) {
  static const std::vector<FixedPoseObservation> kNone;
  struct Pending {
    std::vector<VarKey> keys;
    MatrixXd H;
    VectorXd r;
  };
  std::vector<Pending> pending;
  std::vector<State::NewVariable> new_vars;
  std::vector<SlamFeature> new_feats;
  for (const FeatureTrack& track : candidates) {
    if (static_cast<int>(state->slam.size() + new_feats.size()) >= options_.max_features) break;
    if (state->slam.count(track.id)) continue;
    const std::vector<FixedPoseObservation>* fx = &kNone;
    if (fixed) {
      auto it = fixed->find(track.id);
      if (it != fixed->end()) fx = &it->second;
    }
    // Anchor: the newest observation that has a clone.
    int64_t anchor = -1;
    for (const FeatureObservation& o : track.observations)
      if (state->clones.count(o.t_ns)) anchor = o.t_ns;
    if (anchor < 0) {
      ++stats->init_rejected;
      continue;
    }
    const auto views = TriangulationViewsOf(*state, track, *fx, lin_.sigma);
    const TriangulationResult tri = Triangulate(views, tri_);
    if (!tri.ok()) {
      ++stats->init_rejected;
      continue;
    }
    const Clone& ca = state->clones.at(anchor);
    const Vec3 p_ac =
        state->R_imu_cam.transpose() *
        (ca.R_world_imu.transpose() * (tri.p_world - ca.p_world_imu) - state->p_imu_cam);
    if (!(p_ac.z() > tri_.min_depth)) {
      ++stats->init_rejected;
      continue;
    }
    SlamFeature feat;
    feat.id = track.id;
    feat.anchor_t_ns = anchor;
    feat.f = WorldToAnchored(tri.p_world, ca.R_world_imu, ca.p_world_imu, state->R_imu_cam,
                             state->p_imu_cam);
    // Stack every observation's system (feature not in the state yet: H_f apart).
    std::vector<FeatureSystem> rows;
    bool ok = true;
    for (const FeatureObservation& o : track.observations) {
      if (!state->clones.count(o.t_ns)) continue;
      FeatureSystem s;
      if (!BuildObservation(*state, feat, o.t_ns, o.xy, &s)) {
        ok = false;
        break;
      }
      rows.push_back(std::move(s));
    }
    for (const FixedPoseObservation& o : *fx) {
      FeatureSystem s;
      if (!BuildFixedObservation(*state, feat, o, &s)) {
        ok = false;
        break;
      }
      rows.push_back(std::move(s));
    }
    if (!ok || rows.size() < 2) {
      ++stats->init_rejected;
      continue;
    }
    StackedSystem st = StackSystems(rows);
    MatrixXd Hf(st.r.size(), 3);
    int row = 0;
    for (const FeatureSystem& s : rows) {
      Hf.middleRows(row, s.H_f.rows()) = s.H_f;
      row += static_cast<int>(s.H_f.rows());
    }
    const int m = static_cast<int>(st.r.size());
    Eigen::HouseholderQR<MatrixXd> qr(Hf);
    st.H.applyOnTheLeft(qr.householderQ().transpose());
    st.r.applyOnTheLeft(qr.householderQ().transpose());
    const Mat3 R1 = qr.matrixQR().topRows<3>().triangularView<Eigen::Upper>();
    if (!(R1.diagonal().cwiseAbs().minCoeff() > 1e-9 * R1.diagonal().cwiseAbs().maxCoeff())) {
      ++stats->init_rejected;
      continue;
    }
    if (fx->empty()) EnforceGaugeNullspace(*state, st.vars, lin_, &st.H);
    const MatrixXd Hx1 = st.H.topRows(3);
    const VectorXd r1 = st.r.head(3);
    const MatrixXd Hx2 = st.H.bottomRows(m - 3);
    const VectorXd r2 = st.r.tail(m - 3);
    if (m - 3 > 0) {
      const double d2 = WhitenedMahalanobis(*state, st.vars, Hx2, r2);
      if (!(d2 <= options_.chi2_multiplier * chi2_.Quantile(m - 3))) {
        ++stats->init_rejected;
        continue;
      }
    }
    const Mat3 R1inv = R1.inverse();
    std::vector<VarJacobian> J;
    int c = 0;
    for (const StateVariable* v : st.vars) {
      J.push_back({v->type, v->id, -R1inv * Hx1.middleCols(c, v->size)});
      c += v->size;
    }
    const std::vector<VarKey> keys = KeysOf(st.vars);
    State::NewVariable nv;
    nv.type = VarType::kSlamFeature;
    nv.id = static_cast<int64_t>(track.id);
    nv.size = 3;
    nv.J = std::move(J);
    nv.Q = R1inv * R1inv.transpose();
    new_vars.push_back(std::move(nv));
    feat.f += R1inv * r1;
    feat.f_fej = feat.f;
    feat.last_seen_t_ns = track.observations.back().t_ns;
    new_feats.push_back(feat);
    if (m - 3 > 0) pending.push_back({keys, Hx2, r2});
  }
  // All new features join the state at once (their cross-covariances come
  // from their Jacobians on the old state; no update happened in between).
  NV_RETURN_IF_ERROR(state->AddVariables(new_vars));
  for (const SlamFeature& f : new_feats) {
    state->slam[f.id] = f;
    initialized->push_back(f.id);
    ++stats->initialized;
  }
  if (pending.empty()) return Status::Ok();
  // One update with the nullspace parts (pointers re-resolved after the inserts).
  std::vector<FeatureSystem> systems;
  for (Pending& p : pending) {
    FeatureSystem s;
    if (!ResolveKeys(*state, p.keys, &s.vars)) continue;
    s.H_x = std::move(p.H);
    s.r = std::move(p.r);
    systems.push_back(std::move(s));
  }
  StackedSystem st = StackSystems(systems);
  CompressMeasurements(&st.H, &st.r);
  return state->EkfUpdateIsotropic(st.vars, st.H, st.r, 1.0);
}

Status SlamFeatures::ApplySystems(State* state, std::vector<FeatureSystem>* systems, int* used,
                                  int* rejected) {
  std::vector<FeatureSystem> good;
  for (FeatureSystem& s : *systems) {
    const double d2 = WhitenedMahalanobis(*state, s.vars, s.H_x, s.r);
    if (!(d2 <= options_.chi2_multiplier * chi2_.Quantile(static_cast<int>(s.r.size())))) {
      ++*rejected;
      continue;
    }
    ++*used;
    good.push_back(std::move(s));
  }
  if (good.empty()) return Status::Ok();
  return EkfUpdateSparse(state, good);
}

Status SlamFeatures::Update(State* state, int64_t t_ns,
                            const std::vector<std::pair<FeatureId, Vec2>>& obs, SlamStats* stats) {
  std::vector<FeatureSystem> systems;
  std::vector<FeatureId> ids;
  for (const auto& [id, z] : obs) {
    auto it = state->slam.find(id);
    if (it == state->slam.end()) continue;
    it->second.last_seen_t_ns = t_ns;
    if (it->second.anchor_t_ns == t_ns) continue;  // cannot happen for old features
    FeatureSystem s;
    if (!BuildObservation(*state, it->second, t_ns, z, &s)) {
      ++stats->rejected;
      continue;
    }
    systems.push_back(std::move(s));
    ids.push_back(id);
  }
  // Per-feature gate (track rejections so persistent outliers are removed).
  std::vector<FeatureSystem> good;
  for (size_t i = 0; i < systems.size(); ++i) {
    FeatureSystem& s = systems[i];
    SlamFeature& f = state->slam.at(ids[i]);
    const double d2 = WhitenedMahalanobis(*state, s.vars, s.H_x, s.r);
    if (!(d2 <= options_.chi2_multiplier * chi2_.Quantile(static_cast<int>(s.r.size())))) {
      ++stats->rejected;
      ++f.consecutive_rejections;
      continue;
    }
    f.consecutive_rejections = 0;
    ++f.num_updates;
    ++stats->updated;
    good.push_back(std::move(s));
  }
  if (!good.empty()) NV_RETURN_IF_ERROR(EkfUpdateSparse(state, good));
  // Drop features with an invalid depth or repeated rejections.
  std::vector<FeatureId> drop;
  for (const auto& [id, f] : state->slam) {
    const double depth = 1.0 / f.f.z();
    if (!(f.f.z() > 0) || depth < 0.5 * tri_.min_depth || depth > 2.0 * tri_.max_depth ||
        f.consecutive_rejections >= 3) {
      drop.push_back(id);
    }
  }
  NV_RETURN_IF_ERROR(RemoveMany(state, drop));
  stats->removed += static_cast<int>(drop.size());
  return Status::Ok();
}

Status SlamFeatures::RemoveMany(State* state, const std::vector<FeatureId>& ids) {
  std::vector<std::pair<VarType, int64_t>> keys;
  for (FeatureId id : ids) {
    if (!state->slam.count(id)) continue;
    state->slam.erase(id);
    keys.emplace_back(VarType::kSlamFeature, static_cast<int64_t>(id));
  }
  return state->RemoveVariables(keys);
}

Status SlamFeatures::UpdateFixed(State* state,
                                 const std::vector<std::pair<FeatureId, FixedPoseObservation>>& obs,
                                 SlamStats* stats) {
  std::vector<FeatureSystem> systems;
  for (const auto& [id, o] : obs) {
    auto it = state->slam.find(id);
    if (it == state->slam.end()) continue;
    FeatureSystem s;
    if (!BuildFixedObservation(*state, it->second, o, &s)) continue;
    systems.push_back(std::move(s));
  }
  int rejected = 0;
  NV_RETURN_IF_ERROR(ApplySystems(state, &systems, &stats->fixed_used, &rejected));
  stats->rejected += rejected;
  return Status::Ok();
}

Status SlamFeatures::Remove(State* state, FeatureId id) {
  if (!state->slam.count(id)) return Status::Ok();
  state->slam.erase(id);
  return state->RemoveVariable(VarType::kSlamFeature, static_cast<int64_t>(id));
}

Status SlamFeatures::RemoveLost(State* state, int64_t t_ns, SlamStats* stats) {
  std::vector<FeatureId> lost;
  for (const auto& [id, f] : state->slam)
    if (f.last_seen_t_ns < t_ns) lost.push_back(id);
  NV_RETURN_IF_ERROR(RemoveMany(state, lost));
  stats->removed += static_cast<int>(lost.size());
  return Status::Ok();
}

Status SlamFeatures::Reanchor(State* state, int64_t t_old, int64_t t_new, SlamStats* stats) {
  if (t_old == t_new) return Status::Ok();
  auto ia = state->clones.find(t_old);
  auto ib = state->clones.find(t_new);
  if (ia == state->clones.end() || ib == state->clones.end()) {
    return InternalError("slam: re-anchoring between absent clones");
  }
  const Clone& A = ia->second;
  const Clone& B = ib->second;
  const bool calib = state->Find(VarType::kExtrinsic) != nullptr;
  std::vector<FeatureId> ids, drop;
  for (const auto& [id, f] : state->slam)
    if (f.anchor_t_ns == t_old) ids.push_back(id);
  for (FeatureId id : ids) {
    SlamFeature& f = state->slam.at(id);
    AnchoredJacobians Ja;
    const Vec3 p_w =
        AnchoredToWorld(f.f, A.R_world_imu, A.p_world_imu, state->R_imu_cam, state->p_imu_cam, &Ja);
    PointInCameraJacobians Jb;
    const Vec3 p_bc =
        PointInCamera(B.R_world_imu, B.p_world_imu, state->R_imu_cam, state->p_imu_cam, p_w, &Jb);
    if (!(p_bc.z() > 0.5 * tri_.min_depth)) {
      drop.push_back(id);
      continue;
    }
    const Mat3 D = InverseDepthJacobian(p_bc);
    const Mat3 Dw = D * Jb.d_pworld;
    std::vector<VarJacobian> J;
    J.push_back({VarType::kSlamFeature, static_cast<int64_t>(id), Dw * Ja.d_f});
    MatrixXd JA(3, 6), JB(3, 6);
    JA << Dw * Ja.d_theta_a, Dw * Ja.d_p_a;
    JB << D * Jb.d_theta, D * Jb.d_p;
    J.push_back({VarType::kClone, t_old, JA});
    J.push_back({VarType::kClone, t_new, JB});
    if (calib) {
      MatrixXd JE(3, 6);
      JE << D * Jb.d_theta_c + Dw * Ja.d_theta_c, D * Jb.d_p_c + Dw * Ja.d_p_c;
      J.push_back({VarType::kExtrinsic, 0, JE});
    }
    NV_RETURN_IF_ERROR(
        state->TransformVariable(VarType::kSlamFeature, static_cast<int64_t>(id), J));
    // First estimate moved with the first-estimate poses.
    const Vec3 p_w_fej = AnchoredToWorld(f.f_fej, A.R_world_imu_fej, A.p_world_imu_fej,
                                         state->R_imu_cam, state->p_imu_cam);
    const Vec3 p_bc_fej = PointInCamera(B.R_world_imu_fej, B.p_world_imu_fej, state->R_imu_cam,
                                        state->p_imu_cam, p_w_fej);
    f.f = Vec3(p_bc.x() / p_bc.z(), p_bc.y() / p_bc.z(), 1.0 / p_bc.z());
    f.f_fej = p_bc_fej.z() > 0 ? Vec3(p_bc_fej.x() / p_bc_fej.z(), p_bc_fej.y() / p_bc_fej.z(),
                                      1.0 / p_bc_fej.z())
                               : f.f;
    f.anchor_t_ns = t_new;
    ++stats->reanchored;
  }
  for (FeatureId id : drop) {
    NV_RETURN_IF_ERROR(Remove(state, id));
    ++stats->removed;
  }
  return Status::Ok();
}

}  // namespace nerfvins::estimator
