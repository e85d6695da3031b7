// The NeRF-VINS map update (Katragadda et al. 2023, sec. III-C): an update
// type of the estimator beside the MSCKF (msckf_update.h), SLAM
// (slam_features.h) and ZUPT (zupt.h) updates.
//
// INPUT (MapObservations): what the map worker (map/map_worker.h) found for
// the live image at clone k: the inlier pixel pairs between the live image
// and a view of the prior map rendered at a known pose T_world_rendered (NOT
// in the state) with their undistorted normalized coordinates, the rendered
// view's camera, and the rendered depth where the renderer gives one. With
// it, the KLT features tracked at clone k (for the track association).
//
// MEASUREMENT MODELS (frames: world, render = the rendered camera, OpenCV
// axes; z is an undistorted normalized coordinate):
//
//   bearing (paper eq. 8): a feature p_world_f seen from the rendered pose,
//       z = pi(p_render_f),   p_render_f = R_render_world (p_world_f - p_world_render),
//       d z / d p_world_f        = dpi R_render_world
//       d z / d dphi_render      = dpi [p_render_f]x     (R_world_render = R^ Exp(dphi))
//       d z / d dp_world_render  = -dpi R_render_world
//   with dpi = d pi / d p (measurement.h ProjectNormalized). The rendered
//   pose comes from the map alignment T_map_world, whose uncertainty is not
//   in the state: it enters the noise (paper eq. 9),
//       C = (sigma_px / f_render)^2 I + sigma_R^2 J_R J_R^T + sigma_p^2 J_p J_p^T,
//       J_R = dpi [p_render_f]x,   J_p = dpi R_render_world,
//   evaluated at p_render_f = d (z_x, z_y, 1), d the rendered depth (world
//   metres) or nominal_depth_m without one.
//
//   bearing + depth (2D-3D, mode bearing_depth, beyond the paper): the map
//   point p_world = T_world_render (d (z_x, z_y, 1)) observed by the live
//   camera of clone k (p_cam: measurement.h PointInCamera),
//       r = z_live - pi(p_cam(clone k, p_world)),
//       noise C = C_xy + H_p C_p H_p^T,  H_p = dpi d p_cam / d p_world,
//       C_xy = (sigma_px / f_live)^2 I,
//       C_p  = R_wr (sd^2 u u^T) R_wr^T + (sigma_p^2 + 1e-8) I + (sigma_R d)^2 I
//              + (sigma_px / f_render d)^2 I,   sd = sigma_depth_rel d, u = the unit ray;
//   Jacobians on clone k (and the extrinsics when calibrated), linearized at
//   the current estimate (the map observes the gauge: no FEJ or
//   observability treatment). Chi^2 gated per point (2 dof, the MSCKF's
//   multiplier), then stacked, compressed and applied in one EKF update.
//
// TRACK ASSOCIATION: a live keypoint within track_association_px of a KLT
// feature at clone k (the nearest; ties to the later feature) joins that
// track:
//   * a SLAM feature: a direct SLAM update with the rendered view
//     (SlamFeatures::UpdateFixed, chi^2 gated);
//   * a live track: the view waits for the track and is stacked with the
//     track's real observations when the MSCKF uses it (nullspace update,
//     msckf_update.h);
//   * otherwise (no track, or its track already ended): the point is used at
//     once, triangulated from the live and the rendered view, projected onto
//     the nullspace of its position and chi^2 gated (MsckfUpdater::ProcessTrack);
//     the accepted points are stacked, compressed and applied in one update.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/yaml_reader.h"
#include "server/estimator/feature_update.h"
#include "server/estimator/frontend/feature_database.h"
#include "server/estimator/frontend/tracker.h"
#include "server/estimator/measurement.h"
#include "server/estimator/msckf_update.h"
#include "server/estimator/slam_features.h"
#include "server/estimator/state.h"

namespace nerfvins::estimator {

enum class MapUpdateMode { kBearing = 0, kBearingDepth = 1 };
const char* MapUpdateModeName(MapUpdateMode m);
/// "bearing" | "bearing_depth".
Result<MapUpdateMode> ParseMapUpdateMode(const std::string& name);

/// The measurement keys of a preset's `map:` section (the render + match keys
/// are the worker's, map/map_worker.h; the session keys the localizer's).
struct MapUpdateOptions {
  /// Pixel noise of a matched keypoint of the finest detection scale, per
  /// axis, in each image. A keypoint detected at a coarser scale s (its size
  /// over the smallest keypoint size of its image, MapMatch::live_scale /
  /// rendered_scale) has sigma_px * s: the live keypoint's own error, not the
  /// KLT tracks' msckf.pixel_sigma. > 0.
  double sigma_px = 1.5;
  /// Uncertainty of T_map_world (paper eq. 9), per axis: rotation in degrees
  /// and position in world metres. >= 0.
  double sigma_align_rot_deg = 0.0;
  double sigma_align_pos_m = 0.0;
  /// Depth at which eq. 9 is evaluated when the renderer gives none, world
  /// metres. > 0.
  double nominal_depth_m = 2.0;
  /// bearing | bearing_depth (matches with a rendered depth become 2D-3D
  /// constraints; the others stay bearings).
  MapUpdateMode mode = MapUpdateMode::kBearing;
  /// bearing_depth: std of the rendered depth, relative to the depth. > 0.
  double sigma_depth_rel = 0.01;
  /// A live keypoint within this many pixels of a KLT feature at the clone
  /// belongs to that track. > 0.
  double track_association_px = 2.0;
  /// A match attached to a KLT track is moved onto the track: the rendered
  /// coordinate is shifted by the offset d = xy_klt - xy_live between the
  /// KLT feature and the live keypoint (the rendered view is ~10 cm beside
  /// the live camera with the same orientation, so the live-to-rendered map
  /// is the identity up to O(baseline / depth)). The error of that transfer
  /// enters the view's noise as (track_offset_rel_sigma |d|)^2 I. [0, 1].
  double track_offset_rel_sigma = 0.1;
  /// Move matches onto their KLT feature as above. false: the rendered view
  /// keeps the live keypoint's coordinate (the behaviour before issue 13).
  bool move_onto_track = true;
  /// Noise of the live keypoint of a match used at once (no live track),
  /// px: 0 (default) = its own, sigma_px times its detection scale; > 0 = this
  /// fixed value (e.g. msckf.pixel_sigma, the behaviour before issue 13).
  /// [0, 1000].
  double live_sigma_px = 0.0;
  /// A keypoint's sigma grows with its detection scale (sigma_px * scale, in
  /// both images). false: sigma_px for every keypoint.
  bool keypoint_scale_noise = true;

  /// Errors name "<prefix>.<field>" (prefix "map" in a preset).
  Status Validate(const std::string& prefix = "map") const;
};

/// Reads the keys above from a `map:` mapping (the caller reads the other
/// keys of the section and calls Finish). Does not validate.
Status ReadMapUpdateOptions(YamlReader* reader, MapUpdateOptions* options);

/// One inlier match between the live and the rendered image: the pixel pair
/// and its undistorted normalized coordinates (the worker computes them for
/// its geometric check; the live camera's model and rendered_camera's).
struct MapMatch {
  Vec2 uv_live = Vec2::Zero();      ///< distorted pixel in the live image
  Vec2 uv_rendered = Vec2::Zero();  ///< pixel in the rendered image (rendered_camera)
  Vec2 xy_live = Vec2::Zero();      ///< undistorted normalized coordinate of uv_live
  Vec2 z_rendered = Vec2::Zero();   ///< undistorted normalized coordinate of uv_rendered
  /// Rendered depth (z of the point in the rendered camera), world metres;
  /// <= 0 or not finite: none.
  double depth_m = 0.0;
  /// Detection scale of each keypoint: its size over the smallest keypoint
  /// size in its image (1 = the finest scale; ORB: 1.2^octave). >= 1.
  double live_scale = 1.0;
  double rendered_scale = 1.0;
};

/// The input of the map update: the map worker's result for one clone.
struct MapObservations {
  int64_t clone_t_ns = 0;  ///< the clone (image stamp) the live image belongs to
  SE3d T_world_rendered;   ///< the pose the renderer actually used, in world
  Camera rendered_camera;  ///< intrinsics of uv_rendered (its focal length sets the pixel noise)
  std::vector<MapMatch> matches;
};

/// A modelled bearing (eq. 8-9): one rendered view of a live point.
struct MapBearing {
  /// The track of the live feature (0: none). A live track keeps the view
  /// until the track is used by the MSCKF update (or applies it at once when
  /// the feature is a SLAM feature).
  FeatureId feature_id = 0;
  /// The feature's normalized coordinate in the live image at the clone. With
  /// no (or no longer tracked) feature_id, the point is used at once from this
  /// coordinate and the rendered view(s) of the same point.
  Vec2 live_xy = Vec2::Zero();
  bool has_live_xy = false;
  /// Noise of live_xy, per axis, normalized units (the live keypoint's own
  /// error, or the KLT feature's position when the match was moved onto a
  /// track; used when the point is used at once).
  Vec2 live_sigma_xy = Vec2(1.0 / 400.0, 1.0 / 400.0);
  /// Bearings of the same point without a track share this key (> 0) to be
  /// triangulated together; 0 = a point of its own.
  int point_key = 0;
  /// The rendered view: pose, normalized coordinate and its covariance (eq. 9,
  /// normalized units^2).
  FixedPoseObservation view;
};

/// A modelled 2D-3D constraint: a known map point seen by the live image.
struct MapPoint {
  Vec3 p_world = Vec3::Zero();
  Mat3 cov_p_world = Mat3::Identity() * 1e-4;  ///< m^2
  Vec2 live_xy = Vec2::Zero();                 ///< normalized coordinate
  Mat2 cov_xy = Mat2::Identity() * 1e-6;       ///< normalized units^2
};

/// The measurements of one map result, in match order.
struct MapMeasurements {
  std::vector<MapBearing> bearings;
  std::vector<MapPoint> points;
  int moved_onto_track = 0;  ///< bearings shifted onto their KLT feature (Model)
};

/// What a map update did.
struct MapUpdateReport {
  int bearings = 0;          ///< bearings offered
  int attached = 0;          ///< views kept for a live track's MSCKF update
  int slam_applied = 0;      ///< views applied to SLAM features
  int immediate_used = 0;    ///< bearing points used at once
  int rejected = 0;          ///< bearings: failed triangulation or the chi^2 gate
  int moved_onto_track = 0;  ///< bearings whose match was shifted onto its KLT feature
  int dropped = 0;           ///< bearings with no live track and no live coordinate
  int points = 0;            ///< 2D-3D constraints offered
  int points_used = 0;
  int points_rejected = 0;  ///< behind the camera or the chi^2 gate
  /// Each part (bearings, 2D-3D) that was offered and reached the filter.
  bool bearings_applied = false;
  bool points_applied = false;
  /// Why a part did not reach the filter (a numerical failure of its EKF
  /// update; the state is then as before that part).
  std::string message;
  bool applied() const { return bearings_applied || points_applied; }
};

// ---- the models ------------------------------------------------------------------

/// Eq. 8: the bearing of p_world from a camera at T_world_render, with its
/// Jacobians (see the file comment; each may be null). False (outputs
/// untouched) when the point is less than min_depth in front of the camera.
bool MapBearingModel(const SE3d& T_world_render, const Vec3& p_world, Vec2* z,
                     Mat23* d_z_d_p_world = nullptr, Mat23* d_z_d_theta_render = nullptr,
                     Mat23* d_z_d_p_render = nullptr, double min_depth = 1e-6);

/// Eq. 9: the noise of a bearing z of the point p_render (in the rendered
/// camera) whose pose has orientation R_render_world: sigma_z^2 I (sigma_z in
/// normalized units) plus the alignment sigmas (rad, m) through J_R and J_p.
Mat2 MapBearingNoise(const Vec3& p_render, const Mat3& R_render_world, double sigma_z,
                     double sigma_rot_rad, double sigma_pos_m);

/// The nearest of `features` within sqrt(radius2_px) pixels of uv (ties: the
/// later one in the list); 0 when none.
FeatureId AssociateTrack(const Vec2& uv, const std::vector<ActiveFeature>& features,
                         double radius2_px);

/// AssociateTrack for many keypoints against the same features: the features
/// are sorted by u once, each query looks only at those within the radius in
/// u (O(log n + k) instead of O(n)). Same result as AssociateTrack.
/// `features` must outlive the associator.
class TrackAssociator {
 public:
  TrackAssociator(const std::vector<ActiveFeature>& features, double radius2_px);
  FeatureId Nearest(const Vec2& uv) const;
  /// The nearest feature itself; null when none.
  const ActiveFeature* NearestFeature(const Vec2& uv) const;

 private:
  const std::vector<ActiveFeature>& features_;
  double radius2_;
  double window_;                             ///< half-width of the u window, px
  std::vector<std::pair<double, int>> by_u_;  ///< (u, index in features_)
};

// ---- the update ------------------------------------------------------------------

/// The map update of one estimator (its options and the live camera).
class MapUpdater {
 public:
  MapUpdater(const MapUpdateOptions& options, const Camera& live_camera)
      : options_(options), live_camera_(live_camera) {}

  /// The measurement models of one map result: for every match (one with a
  /// non-finite coordinate is left out) its bearing (eq. 8-9) or, in mode
  /// bearing_depth with a rendered depth, its 2D-3D constraint, and the
  /// association of its live pixel with the features tracked at the clone.
  MapMeasurements Model(const MapObservations& obs,
                        const std::vector<ActiveFeature>& tracks_at_clone) const;

  /// Checks measurements before any is used: INVALID_ARGUMENT naming the
  /// first non-finite value or covariance that is not positive definite.
  static Status Validate(const MapMeasurements& m);

  /// Fuses bearings for clone `clone_t_ns` (in the state): SLAM views through
  /// `slam`, track views into `pending` (for `msckf`'s later update of the
  /// track), the others at once. Errors: a numerical failure of an EKF
  /// update (the updates before it stay applied).
  static Status UpdateBearings(State* state, int64_t clone_t_ns,
                               const std::vector<MapBearing>& bearings,
                               const FeatureDatabase& database, MsckfUpdater* msckf,
                               SlamFeatures* slam, FixedObservationMap* pending,
                               MapUpdateReport* report);

  /// Fuses 2D-3D constraints on clone `clone_t_ns` (in the state), chi^2
  /// gated with msckf's threshold. Errors: a numerical failure of the update
  /// (the state unchanged).
  static Status UpdatePoints(State* state, int64_t clone_t_ns, const std::vector<MapPoint>& points,
                             MsckfUpdater* msckf, MapUpdateReport* report);

  const MapUpdateOptions& options() const { return options_; }

 private:
  MapUpdateOptions options_;
  Camera live_camera_;
};

}  // namespace nerfvins::estimator
