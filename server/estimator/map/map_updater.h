// The NeRF-VINS map update (Katragadda et al. 2023, section III-C).
//
// For a live image at clone time k the updater
//   1. asks the renderer for the view of the prior map at a virtual camera
//      `baseline` metres to the right of the current camera estimate,
//          T_map_render = T_map_world * T_world_cam(k) * Translation(b, 0, 0),
//      at a fraction of the live resolution, and upsamples it to the live
//      size (FSRCNN via cv::dnn_superres when a model file is given, else
//      bicubic);
//   2. detects + describes features on the live and on the rendered image
//      (a descriptor plugin), matches them (ratio test + mutual check) and
//      keeps the matches consistent with the KNOWN relative pose of the two
//      cameras (symmetric epipolar distance), falling back to a RANSAC on
//      the fundamental matrix when too few survive;
//   3. turns every inlier into a bearing of the live point from the rendered
//      pose, a pose that is not in the state (paper eq. 8):
//          z = pi(R_render_world (p_world_f - p_world_render)),
//      with the noise of the match plus the map-alignment uncertainty (eq. 9):
//          C = (sigma_px / f)^2 I + sigma_R^2 J_R J_R^T + sigma_p^2 J_p J_p^T,
//          J_R = dpi [p_render_f]_x,   J_p = dpi R_render_world,
//      evaluated at the rendered depth (or a nominal depth without one);
//      a match whose live keypoint belongs to a KLT track is attached to that
//      track (fused with its real observations in the MSCKF nullspace update,
//      or applied directly when it is a SLAM feature); otherwise it is used
//      at once, triangulated from the live and the rendered view;
//   4. optionally (mode "bearing_depth") uses the rendered depth: the map
//      point p_world = T_world_rendered * (d * ray) observed by the live
//      camera, a 2D-3D constraint on the clone (beyond the paper).
//
// Rendering and matching run on a worker thread with a queue of one job,
// latest wins (an unstarted job is replaced by a newer frame and counted as
// dropped); the result is applied to clone k when it arrives if k is still in
// the window, so the VIO never waits for the renderer. `synchronous` does the
// same work inline, for tests and exact replays.
//
// Frames: world (the estimator's), map (the prior map; T_map_world is a
// Sim(3): p_map = s R p_world + t), cam (live, OpenCV axes), render (the
// asked virtual camera), rendered (the pose the renderer actually used: the
// keyframe baseline returns its keyframe's pose).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "nerfvins/sdk/yaml_reader.h"
#include "server/estimator/estimator.h"
#include "server/estimator/interfaces/descriptor.h"
#include "server/estimator/interfaces/renderer.h"
#include "server/estimator/map/matcher.h"

namespace nerfvins::estimator {

enum class MapUpdateMode { kBearing = 0, kBearingDepth = 1 };
const char* MapUpdateModeName(MapUpdateMode m);

struct MapUpdaterOptions {
  /// Offset of the virtual camera along the live camera's +x axis, metres in
  /// the world frame (scaled by s into the map). Paper: 0.10 m. Range [0, 10].
  double baseline_m = 0.10;
  /// Render resolution as a fraction of the live image. Range (0, 1].
  double render_scale = 0.5;
  /// Submit a render for every n-th image at most (1 = every image when the
  /// renderer keeps up; later images replace an unstarted job). Range >= 1.
  int every_n_frames = 1;
  /// "bicubic" | "fsrcnn" | "none" (the descriptor then runs on the
  /// render-resolution image).
  std::string upsampler = "bicubic";
  /// FSRCNN weights for cv::dnn_superres (e.g. FSRCNN_x2.pb); the scale is
  /// round(1 / render_scale) and must match the file. Required for "fsrcnn".
  std::string fsrcnn_model;
  /// Descriptor plugin of map sessions, by name ("orb", "akaze", "brisk",
  /// "kaze", "sift", "xfeat", or a path). The updater is handed an instance;
  /// the caller (nerfvins-run, the server) loads this name through the
  /// plugin host, so swapping it is a config change.
  std::string descriptor = "orb";
  /// The descriptor plugin's own configuration (YAML text; "" = its defaults).
  /// In YAML files it may be written as a nested mapping.
  std::string descriptor_config;
  /// Features per image handed to the descriptor plugin (<= 0: its default).
  int max_features = 600;
  /// Descriptor matching (ratio test, mutual check).
  MatcherOptions matcher;
  /// Known-pose epipolar check.
  EpipolarCheckOptions epipolar{3.0, 1e-6};
  /// RANSAC fallback when fewer than min_inliers pass the epipolar check.
  bool ransac_fallback = true;
  FundamentalRansacOptions ransac;
  /// Fewer inliers than this: the update is skipped. Range >= 1.
  int min_inliers = 8;
  /// Pixel noise of a matched keypoint, per axis, in each image. Range > 0.
  double sigma_px = 1.5;
  /// Uncertainty of T_map_world (paper eq. 9), per axis: rotation in degrees
  /// and position in world metres. Range >= 0.
  double sigma_align_rot_deg = 0.0;
  double sigma_align_pos_m = 0.0;
  /// Depth at which eq. 9 is evaluated when the renderer gives none, metres.
  double nominal_depth_m = 2.0;
  /// bearing | bearing_depth.
  MapUpdateMode mode = MapUpdateMode::kBearing;
  /// bearing_depth: std of the rendered depth, relative to the depth.
  double sigma_depth_rel = 0.01;
  /// A live keypoint within this many pixels of a KLT feature belongs to
  /// that track. Range > 0.
  double track_association_px = 2.0;
  /// Do render + match inline on the calling thread (deterministic replays).
  bool synchronous = false;

  Status Validate(const std::string& key_path = "map") const;
};

/// Reads MapUpdaterOptions from a YAML mapping (keys as the fields above;
/// matcher/epipolar/ransac are sub-mappings). Unknown keys are errors.
Status LoadMapUpdaterOptions(YamlReader* reader, MapUpdaterOptions* options);

/// Timings of one render + match job, ms.
struct MapJobTimings {
  double render_ms = 0;
  double upsample_ms = 0;
  double describe_ms = 0;  ///< both images
  double match_ms = 0;     ///< descriptor matching + geometric check
  double total_ms = 0;     ///< the whole job on the worker
};

/// What happened to one job, reported when it is applied (or discarded).
struct MapJobReport {
  int64_t clone_t_ns = 0;
  bool ok = false;      ///< rendered and matched (regardless of the update)
  std::string message;  ///< why it failed or was skipped
  int live_features = 0;
  int rendered_features = 0;
  int matches = 0;  ///< after ratio + mutual
  int inliers = 0;  ///< after the geometric check
  bool used_ransac = false;
  bool applied = false;          ///< reached the filter
  MapUpdateReport update;        ///< what the filter did with the bearings
  MapUpdateReport depth_update;  ///< and with the 2D-3D constraints
  MapJobTimings timings;
  double update_ms = 0;  ///< time spent in the filter, on the caller's thread
};

/// Cumulative counters.
struct MapUpdaterStats {
  int64_t submitted = 0;
  int64_t dropped = 0;    ///< replaced before the worker started them
  int64_t completed = 0;  ///< jobs that finished (ok or not)
  int64_t failed = 0;     ///< renderer/descriptor/matcher errors
  int64_t skipped = 0;    ///< too few inliers
  int64_t stale = 0;      ///< the clone left the window before the result
  int64_t applied = 0;    ///< reached the filter
  int64_t matches = 0;    ///< sum over applied jobs
  int64_t inliers = 0;
};

class MapUpdater {
 public:
  /// Takes ownership of the renderer (with its map loaded) and the
  /// descriptor; T_map_world is the session's alignment to the map.
  static Result<std::unique_ptr<MapUpdater>> Create(const MapUpdaterOptions& options,
                                                    std::unique_ptr<Renderer> renderer,
                                                    std::unique_ptr<DescriptorExtractor> descriptor,
                                                    const Sim3d& T_map_world,
                                                    const CameraCalibration& calibration);
  ~MapUpdater();
  MapUpdater(const MapUpdater&) = delete;
  MapUpdater& operator=(const MapUpdater&) = delete;

  /// Call right after `estimator->AddImage(t_ns, image)` succeeded, on the
  /// estimator's thread. On the images that are due (one in every_n_frames)
  /// it applies the finished jobs whose clone is still in the window, then
  /// submits this image; the other images do no map work. Returns the reports of
  /// the jobs applied or discarded in this call (in synchronous mode: this
  /// image's job).
  Result<std::vector<MapJobReport>> OnFrame(Estimator* estimator, int64_t t_ns,
                                            const cv::Mat& image);

  /// Waits for the running job (if any) and applies it; for orderly ends.
  Result<std::vector<MapJobReport>> Flush(Estimator* estimator);

  MapUpdaterStats stats() const;
  const MapUpdaterOptions& options() const { return options_; }
  const Sim3d& T_map_world() const { return T_map_world_; }
  std::string renderer_name() const;
  std::string descriptor_name() const;

 private:
  struct Job;
  struct Result_;
  MapUpdater(const MapUpdaterOptions& options, std::unique_ptr<Renderer> renderer,
             std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
             const CameraCalibration& calibration);

  Status Init();
  void WorkerLoop();
  /// Render + match (any thread): fills the observations of `out`.
  void RunJob(const Job& job, Result_* out);
  void Apply(Estimator* estimator, Result_* r, std::vector<MapJobReport>* reports);

  MapUpdaterOptions options_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<DescriptorExtractor> descriptor_;
  Sim3d T_map_world_;
  Sim3d T_world_map_;
  CameraCalibration calib_;
  Camera render_camera_;
  struct SuperRes;
  std::unique_ptr<SuperRes> superres_;

  int64_t frame_counter_ = 0;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::unique_ptr<Job> pending_;               ///< waiting for the worker (queue of 1)
  bool busy_ = false;                          ///< the worker is running a job
  std::deque<std::unique_ptr<Result_>> done_;  ///< finished, not yet applied
  bool stop_ = false;
  MapUpdaterStats stats_;
  std::thread worker_;
};

}  // namespace nerfvins::estimator
