#include "server/estimator/map_update.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace nerfvins::estimator {

namespace {

Status CheckRange(bool ok, const std::string& key, const std::string& rule, double value) {
  if (ok) return Status::Ok();
  return InvalidArgumentError(key + " must be " + rule + ", got " + std::to_string(value));
}

}  // namespace

const char* MapUpdateModeName(MapUpdateMode m) {
  return m == MapUpdateMode::kBearingDepth ? "bearing_depth" : "bearing";
}

Result<MapUpdateMode> ParseMapUpdateMode(const std::string& name) {
  if (name == "bearing") return MapUpdateMode::kBearing;
  if (name == "bearing_depth") return MapUpdateMode::kBearingDepth;
  return InvalidArgumentError("must be bearing|bearing_depth, got '" + name + "'");
}

Status MapUpdateOptions::Validate(const std::string& p) const {
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_px > 0 && std::isfinite(sigma_px), p + ".sigma_px", "> 0", sigma_px));
  NV_RETURN_IF_ERROR(CheckRange(sigma_align_rot_deg >= 0, p + ".sigma_align_rot_deg", ">= 0",
                                sigma_align_rot_deg));
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_align_pos_m >= 0, p + ".sigma_align_pos_m", ">= 0", sigma_align_pos_m));
  NV_RETURN_IF_ERROR(
      CheckRange(nominal_depth_m > 0, p + ".nominal_depth_m", "> 0", nominal_depth_m));
  NV_RETURN_IF_ERROR(
      CheckRange(sigma_depth_rel > 0, p + ".sigma_depth_rel", "> 0", sigma_depth_rel));
  NV_RETURN_IF_ERROR(CheckRange(track_association_px > 0, p + ".track_association_px", "> 0",
                                track_association_px));
  NV_RETURN_IF_ERROR(CheckRange(track_offset_rel_sigma >= 0 && track_offset_rel_sigma <= 1,
                                p + ".track_offset_rel_sigma", "in [0, 1]",
                                track_offset_rel_sigma));
  NV_RETURN_IF_ERROR(CheckRange(live_sigma_px >= 0 && live_sigma_px <= 1000, p + ".live_sigma_px",
                                "in [0, 1000]", live_sigma_px));
  return Status::Ok();
}

Status ReadMapUpdateOptions(YamlReader* r, MapUpdateOptions* o) {
  NV_RETURN_IF_ERROR(r->Get("sigma_px", &o->sigma_px));
  NV_RETURN_IF_ERROR(r->Get("sigma_align_rot_deg", &o->sigma_align_rot_deg));
  NV_RETURN_IF_ERROR(r->Get("sigma_align_pos_m", &o->sigma_align_pos_m));
  NV_RETURN_IF_ERROR(r->Get("nominal_depth_m", &o->nominal_depth_m));
  std::string mode = MapUpdateModeName(o->mode);
  NV_RETURN_IF_ERROR(r->Get("mode", &mode));
  Result<MapUpdateMode> m = ParseMapUpdateMode(mode);
  if (!m.ok()) return InvalidArgumentError(r->KeyPath("mode") + " " + m.status().message());
  o->mode = *m;
  NV_RETURN_IF_ERROR(r->Get("sigma_depth_rel", &o->sigma_depth_rel));
  NV_RETURN_IF_ERROR(r->Get("track_association_px", &o->track_association_px));
  NV_RETURN_IF_ERROR(r->Get("track_offset_rel_sigma", &o->track_offset_rel_sigma));
  NV_RETURN_IF_ERROR(r->Get("move_onto_track", &o->move_onto_track));
  NV_RETURN_IF_ERROR(r->Get("live_sigma_px", &o->live_sigma_px));
  NV_RETURN_IF_ERROR(r->Get("keypoint_scale_noise", &o->keypoint_scale_noise));
  return Status::Ok();
}

// ---- models ------------------------------------------------------------------------

bool MapBearingModel(const SE3d& T_world_render, const Vec3& p_world, Vec2* z, Mat23* d_z_d_p_world,
                     Mat23* d_z_d_theta_render, Mat23* d_z_d_p_render, double min_depth) {
  const Mat3 R_render_world = T_world_render.R().transpose();
  const Vec3 p_render = R_render_world * (p_world - T_world_render.p());
  Vec2 h;
  Mat23 dpi;
  if (!ProjectNormalized(p_render, &h, &dpi, min_depth)) return false;
  *z = h;
  if (d_z_d_p_world) *d_z_d_p_world = dpi * R_render_world;
  if (d_z_d_theta_render) *d_z_d_theta_render = dpi * Skew(p_render);
  if (d_z_d_p_render) *d_z_d_p_render = -dpi * R_render_world;
  return true;
}

Mat2 MapBearingNoise(const Vec3& p_render, const Mat3& R_render_world, double sigma_z,
                     double sigma_rot_rad, double sigma_pos_m) {
  Mat2 cov = Mat2::Identity() * std::pow(sigma_z, 2);
  if (!(sigma_rot_rad > 0) && !(sigma_pos_m > 0)) return cov;
  Vec2 z;
  Mat23 dpi;
  if (!ProjectNormalized(p_render, &z, &dpi)) return cov;
  if (sigma_rot_rad > 0) {
    const Mat23 J_R = dpi * Skew(p_render);
    cov += sigma_rot_rad * sigma_rot_rad * J_R * J_R.transpose();
  }
  if (sigma_pos_m > 0) {
    const Mat23 J_p = dpi * R_render_world;
    cov += sigma_pos_m * sigma_pos_m * J_p * J_p.transpose();
  }
  return cov;
}

FeatureId AssociateTrack(const Vec2& uv, const std::vector<ActiveFeature>& features,
                         double radius2_px) {
  FeatureId id = 0;
  double best = radius2_px;
  for (const ActiveFeature& a : features) {
    const double d2 = (a.uv - uv).squaredNorm();
    if (d2 <= best) {
      best = d2;
      id = a.id;
    }
  }
  return id;
}

TrackAssociator::TrackAssociator(const std::vector<ActiveFeature>& features, double radius2_px)
    : features_(features), radius2_(radius2_px) {
  // Slightly wider than the radius: the exact test is on the squared distance.
  window_ = std::sqrt(std::max(radius2_px, 0.0)) * (1.0 + 1e-9) + 1e-9;
  by_u_.reserve(features.size());
  for (size_t i = 0; i < features.size(); ++i) {
    by_u_.emplace_back(features[i].uv.x(), static_cast<int>(i));
  }
  std::sort(by_u_.begin(), by_u_.end());
}

const ActiveFeature* TrackAssociator::NearestFeature(const Vec2& uv) const {
  auto it = std::lower_bound(by_u_.begin(), by_u_.end(),
                             std::make_pair(uv.x() - window_, std::numeric_limits<int>::min()));
  int best_index = -1;
  double best = radius2_;
  for (; it != by_u_.end() && it->first <= uv.x() + window_; ++it) {
    const double d2 = (features_[it->second].uv - uv).squaredNorm();
    // The later feature of the list wins a tie, as in AssociateTrack.
    if (d2 < best || (d2 == best && (best_index < 0 || it->second > best_index))) {
      best = d2;
      best_index = it->second;
    }
  }
  return best_index < 0 ? nullptr : &features_[best_index];
}

FeatureId TrackAssociator::Nearest(const Vec2& uv) const {
  const ActiveFeature* f = NearestFeature(uv);
  return f ? f->id : 0;
}

MapMeasurements MapUpdater::Model(const MapObservations& obs,
                                  const std::vector<ActiveFeature>& tracks) const {
  MapMeasurements out;
  out.bearings.reserve(options_.mode == MapUpdateMode::kBearing ? obs.matches.size() : 0);
  const Camera& cam_r = obs.rendered_camera;
  const Mat3 R_rendered_world = obs.T_world_rendered.R().transpose();
  const double sigma_rot = options_.sigma_align_rot_deg * M_PI / 180.0;
  const double sigma_pos = options_.sigma_align_pos_m;
  const double f_rend_px = 0.5 * (cam_r.fx() + cam_r.fy());
  const double f_live_px = 0.5 * (live_camera_.fx() + live_camera_.fy());
  const TrackAssociator tracks_near(tracks,
                                    options_.track_association_px * options_.track_association_px);
  // A keypoint's detection scale, clamped to [1, 16] (a malformed size from
  // a plugin must not make a measurement free or worthless).
  const bool by_scale = options_.keypoint_scale_noise;
  const auto scale = [by_scale](double s) {
    return by_scale && std::isfinite(s) ? std::clamp(s, 1.0, 16.0) : 1.0;
  };
  for (const MapMatch& m : obs.matches) {
    if (!m.uv_live.allFinite() || !m.xy_live.allFinite() || !m.z_rendered.allFinite()) continue;
    Vec2 xy_live = m.xy_live;
    Vec2 z = m.z_rendered;
    const double sigma_live_px = options_.live_sigma_px > 0
                                     ? options_.live_sigma_px
                                     : options_.sigma_px * scale(m.live_scale);
    const double sigma_rend_px = options_.sigma_px * scale(m.rendered_scale);
    const bool has_depth = std::isfinite(m.depth_m) && m.depth_m > 0;
    const double d_world = has_depth ? m.depth_m : options_.nominal_depth_m;

    if (options_.mode == MapUpdateMode::kBearingDepth && has_depth) {
      const Vec3 p_r = d_world * Vec3(z.x(), z.y(), 1.0);
      MapPoint po;
      po.p_world = obs.T_world_rendered * p_r;
      // Depth noise along the ray plus the alignment and pixel noise.
      const Vec3 ray = p_r.normalized();
      const double sd = options_.sigma_depth_rel * d_world;
      const Mat3 R_wr = obs.T_world_rendered.R();
      po.cov_p_world = R_wr * (sd * sd * ray * ray.transpose()) * R_wr.transpose() +
                       Mat3::Identity() * (sigma_pos * sigma_pos + 1e-8) +
                       Mat3::Identity() * std::pow(sigma_rot * d_world, 2) +
                       Mat3::Identity() * std::pow(sigma_rend_px / f_rend_px * d_world, 2);
      po.live_xy = xy_live;
      po.cov_xy = Mat2::Identity() * std::pow(sigma_live_px / f_live_px, 2);
      out.points.push_back(po);
      continue;
    }

    MapBearing b;
    double offset_var = 0.0;  // normalized units^2
    if (const ActiveFeature* f = tracks_near.NearestFeature(m.uv_live)) {
      b.feature_id = f->id;
      // Move the match onto the KLT feature (see track_offset_rel_sigma).
      Vec2 xy_klt;
      if (options_.move_onto_track && f->uv != m.uv_live &&
          live_camera_.UndistortToNormalized(f->uv, &xy_klt) && xy_klt.allFinite()) {
        const Vec2 d = xy_klt - xy_live;
        z += d;
        xy_live = xy_klt;
        offset_var = std::pow(options_.track_offset_rel_sigma * d.norm(), 2);
        ++out.moved_onto_track;
      }
    }
    const Vec3 p_r = d_world * Vec3(z.x(), z.y(), 1.0);
    b.view.T_world_cam = obs.T_world_rendered;
    b.view.z = z;
    b.view.cov =
        MapBearingNoise(p_r, R_rendered_world, sigma_rend_px / f_rend_px, sigma_rot, sigma_pos) +
        Mat2::Identity() * offset_var;
    b.live_xy = xy_live;
    b.has_live_xy = true;
    b.live_sigma_xy = Vec2(sigma_live_px / live_camera_.fx(), sigma_live_px / live_camera_.fy());
    out.bearings.push_back(b);
  }
  return out;
}

Status MapUpdater::Validate(const MapMeasurements& m) {
  for (size_t i = 0; i < m.bearings.size(); ++i) {
    const MapBearing& o = m.bearings[i];
    Mat2 W;
    if (!o.view.z.allFinite() || !o.view.T_world_cam.matrix().allFinite() ||
        !WhiteningOf(o.view.cov, &W) || (o.has_live_xy && !o.live_xy.allFinite()) ||
        !(o.live_sigma_xy.minCoeff() > 0) || !o.live_sigma_xy.allFinite()) {
      return InvalidArgumentError(
          "map bearing " + std::to_string(i) +
          ": non-finite values, a covariance that is not positive definite or a live sigma "
          "that is not positive");
    }
  }
  for (size_t i = 0; i < m.points.size(); ++i) {
    const MapPoint& o = m.points[i];
    if (!o.p_world.allFinite() || !o.cov_p_world.allFinite() || !o.live_xy.allFinite() ||
        !o.cov_xy.allFinite()) {
      return InvalidArgumentError("map point " + std::to_string(i) + " is not finite");
    }
  }
  return Status::Ok();
}

Status MapUpdater::UpdateBearings(State* state, int64_t clone_t_ns,
                                  const std::vector<MapBearing>& bearings,
                                  const FeatureDatabase& database, MsckfUpdater* msckf,
                                  SlamFeatures* slam, FixedObservationMap* pending,
                                  MapUpdateReport* rep) {
  rep->bearings += static_cast<int>(bearings.size());
  std::vector<std::pair<FeatureId, FixedPoseObservation>> slam_obs;
  // Points used at once: views of one point share a key (> 0); a bearing
  // without a key is a point of its own. They are processed singles first,
  // the latest first, then by increasing key.
  struct Point {
    Vec2 live_xy;
    Vec2 live_sigma_xy;
    std::vector<FixedPoseObservation> views;
  };
  std::vector<const MapBearing*> singles;
  std::map<int, Point> keyed;
  for (const MapBearing& o : bearings) {
    if (o.feature_id != 0 && state->slam.count(o.feature_id)) {
      slam_obs.emplace_back(o.feature_id, o.view);
      continue;
    }
    if (o.feature_id != 0 && database.Contains(o.feature_id)) {
      (*pending)[o.feature_id].push_back(o.view);
      ++rep->attached;
      continue;
    }
    if (!o.has_live_xy) {
      ++rep->dropped;
      continue;
    }
    if (o.point_key > 0) {
      Point& p = keyed[o.point_key];
      p.live_xy = o.live_xy;
      p.live_sigma_xy = o.live_sigma_xy;
      p.views.push_back(o.view);
    } else {
      singles.push_back(&o);
    }
  }
  if (!slam_obs.empty()) {
    SlamStats s;
    NV_RETURN_IF_ERROR(slam->UpdateFixed(state, slam_obs, &s));
    rep->slam_applied += s.fixed_used;
    rep->rejected += s.rejected;
  }
  if (!singles.empty() || !keyed.empty()) {
    std::vector<FeatureSystem> systems;
    systems.reserve(singles.size() + keyed.size());
    FeatureTrack track;  // one observation: the live image at the clone
    track.observations.resize(1);
    track.observations[0].t_ns = clone_t_ns;
    // The live observation is a keypoint of the matcher, not a KLT feature:
    // it is whitened with its own noise (MapBearing::live_sigma_xy).
    LinearizationOptions lin = msckf->linearization();
    lin.drift_sigma = Vec2::Zero();
    auto use = [&](const Vec2& live_xy, const Vec2& live_sigma_xy,
                   const std::vector<FixedPoseObservation>& views) {
      track.observations[0].xy = live_xy;
      lin.sigma = live_sigma_xy;
      FeatureSystem sys;
      Vec3 pw;
      MsckfStats ms;
      if (msckf->ProcessTrack(*state, track, views, &sys, &pw, &ms, &lin)) {
        systems.push_back(std::move(sys));
        ++rep->immediate_used;
      } else {
        ++rep->rejected;
      }
    };
    std::vector<FixedPoseObservation> one(1);
    for (auto it = singles.rbegin(); it != singles.rend(); ++it) {
      one[0] = (*it)->view;
      use((*it)->live_xy, (*it)->live_sigma_xy, one);
    }
    for (const auto& [key, p] : keyed) use(p.live_xy, p.live_sigma_xy, p.views);
    if (!systems.empty()) {
      StackedSystem s = StackSystems(systems);
      CompressMeasurements(&s.H, &s.r);
      NV_RETURN_IF_ERROR(state->EkfUpdateIsotropic(s.vars, s.H, s.r, 1.0));
    }
  }
  return Status::Ok();
}

Status MapUpdater::UpdatePoints(State* state, int64_t clone_t_ns,
                                const std::vector<MapPoint>& points, MsckfUpdater* msckf,
                                MapUpdateReport* rep) {
  rep->points += static_cast<int>(points.size());
  auto it = state->clones.find(clone_t_ns);
  if (it == state->clones.end()) {
    return NotFoundError("map update: no clone at " + std::to_string(clone_t_ns) +
                         " ns in the window");
  }
  const Clone& c = it->second;
  const StateVariable* vc = state->Find(VarType::kClone, clone_t_ns);
  const StateVariable* ve = state->Find(VarType::kExtrinsic);
  const double min_depth = msckf->options().triangulation.min_depth;
  std::vector<FeatureSystem> systems;
  for (size_t i = 0; i < points.size(); ++i) {
    const MapPoint& o = points[i];
    // Linearized at the current estimate: the map observes the gauge, so
    // no first-estimate or observability treatment applies.
    PointInCameraJacobians J;
    const Vec3 p_c_lin = PointInCamera(c.R_world_imu, c.p_world_imu, state->R_imu_cam,
                                       state->p_imu_cam, o.p_world, &J);
    Vec2 h;
    Mat23 dpi;
    if (!ProjectNormalized(p_c_lin, &h, &dpi, min_depth)) {
      ++rep->points_rejected;
      continue;
    }
    const Mat23 Hp = dpi * J.d_pworld;
    const Mat2 cov = o.cov_xy + Hp * o.cov_p_world * Hp.transpose();
    Mat2 W;
    if (!WhiteningOf(cov, &W)) {
      return InvalidArgumentError("map point " + std::to_string(i) +
                                  ": covariance is not positive definite");
    }
    FeatureSystem s;
    s.vars.push_back(vc);
    if (ve) s.vars.push_back(ve);
    s.H_x = MatrixXd::Zero(2, ve ? 12 : 6);
    s.H_x.block<2, 3>(0, 0) = W * dpi * J.d_theta;
    s.H_x.block<2, 3>(0, 3) = W * dpi * J.d_p;
    if (ve) {
      s.H_x.block<2, 3>(0, 6) = W * dpi * J.d_theta_c;
      s.H_x.block<2, 3>(0, 9) = W * dpi * J.d_p_c;
    }
    s.r = W * (o.live_xy - h);
    const double d2 = WhitenedMahalanobis(*state, s.vars, s.H_x, s.r);
    if (!(d2 <= msckf->Chi2Threshold(2))) {
      ++rep->points_rejected;
      continue;
    }
    systems.push_back(std::move(s));
    ++rep->points_used;
  }
  if (!systems.empty()) {
    StackedSystem s = StackSystems(systems);
    CompressMeasurements(&s.H, &s.r);
    NV_RETURN_IF_ERROR(state->EkfUpdateIsotropic(s.vars, s.H, s.r, 1.0));
  }
  return Status::Ok();
}

}  // namespace nerfvins::estimator
