// The map worker of the NeRF-VINS map update (Katragadda et al. 2023,
// section III-C, steps 1-2): it renders and matches, and returns plain map
// observations. It never sees the estimator; the measurement models and the
// fusion are the estimator's (server/estimator/map_update.h), and the
// Localizer (localizer.h) moves the data between the two.
//
// For a live image at clone time k (a MapJob: the clone's camera pose, the
// grey live image) the worker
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
//   3. returns the inliers as MapObservations: pixel pairs with their
//      undistorted normalized coordinates (a pair that cannot be undistorted
//      is left out), the pose the renderer actually used in world
//      (T_world_rendered = T_world_map * T_map_rendered: the keyframe
//      baseline returns its keyframe's pose), the rendered camera (after
//      upsampling), and the rendered depth at each match in world metres
//      (the map's depth / s; none at invalid pixels and depth edges).
//
// Threading: with `threaded`, jobs run on the worker's own thread behind a
// queue of one job, latest wins (an unstarted job is replaced by a newer one
// and counted as dropped); finished results wait for TakeResults (at most 4:
// older ones are evicted and counted). Without, Submit runs the job inline.
// The lock guards only that hand-off and the counters; the caller applies
// results on its own thread.
//
// Frames: world (the estimator's), map (the prior map; T_map_world is a
// Sim(3): p_map = s R p_world + t), cam (live, OpenCV axes), render (the
// asked virtual camera), rendered (the pose the renderer actually used).
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <string>
#include <thread>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "nerfvins/sdk/yaml_reader.h"
#include "server/estimator/frontend/tracker.h"
#include "server/estimator/interfaces/descriptor.h"
#include "server/estimator/interfaces/renderer.h"
#include "server/estimator/map/matcher.h"
#include "server/estimator/map_update.h"
#include "server/sensor/types.h"

namespace nerfvins::estimator {

/// The render + match keys of a preset's `map:` section.
struct MapWorkerOptions {
  /// Offset of the virtual camera along the live camera's +x axis, metres in
  /// the world frame (scaled by s into the map). Paper: 0.10 m. Range [0, 10].
  double baseline_m = 0.10;
  /// Render resolution as a fraction of the live image. Range (0, 1].
  double render_scale = 0.5;
  /// "bicubic" | "fsrcnn" | "none" (the descriptor then runs on the
  /// render-resolution image).
  std::string upsampler = "bicubic";
  /// FSRCNN weights for cv::dnn_superres (e.g. FSRCNN_x2.pb); the scale is
  /// round(1 / render_scale) and must match the file. Required for "fsrcnn".
  std::string fsrcnn_model;
  /// Features per image handed to the descriptor plugin (<= 0: its default).
  int max_features = 600;
  /// Descriptor matching (ratio test, mutual check).
  MatcherOptions matcher;
  /// Known-pose epipolar check.
  EpipolarCheckOptions epipolar{3.0, 1e-6};
  /// RANSAC fallback when fewer than min_inliers pass the epipolar check.
  bool ransac_fallback = true;
  FundamentalRansacOptions ransac;
  /// Fewer inliers than this: the job is skipped (no observations). >= 1.
  int min_inliers = 8;

  /// Errors name "<prefix>.<field>".
  Status Validate(const std::string& prefix = "map") const;
};

/// Reads the keys above from a `map:` mapping (the caller reads the other
/// keys of the section and calls Finish). Does not validate.
Status ReadMapWorkerOptions(YamlReader* reader, MapWorkerOptions* options);

/// One render + match request.
struct MapJob {
  int64_t clone_t_ns = 0;
  SE3d T_world_cam;  ///< the clone's camera pose (current estimate)
  cv::Mat grey;      ///< the live image, CV_8UC1, not shared with a buffer the caller reuses
  /// The front end's features at the clone: not used by the worker, handed
  /// back with the result (the map update's track association needs them).
  std::vector<ActiveFeature> tracks_at_clone;
};

/// Timings of one render + match job, ms.
struct MapJobTimings {
  double render_ms = 0;
  double upsample_ms = 0;
  double describe_ms = 0;  ///< both images
  double match_ms = 0;     ///< descriptor matching + geometric check
  double total_ms = 0;     ///< the whole job on the worker
};

/// What happened to one job. The worker fills the job part; the caller that
/// applies the observations (the Localizer) fills `applied`, `update` and
/// `update_ms`.
struct MapJobReport {
  int64_t clone_t_ns = 0;
  bool ok = false;       ///< rendered and matched (regardless of the update)
  bool skipped = false;  ///< ok, but fewer than min_inliers inliers: no observations
  std::string message;   ///< why it failed, was skipped or did not reach the filter
  int live_features = 0;
  int rendered_features = 0;
  int matches = 0;  ///< after ratio + mutual
  int inliers = 0;  ///< after the geometric check
  bool used_ransac = false;
  MapJobTimings timings;
  // ---- filled by the caller ----
  bool applied = false;    ///< reached the filter
  MapUpdateReport update;  ///< what the filter did with the observations
  double update_ms = 0;    ///< the map update on the caller's (estimator) thread
};

/// The result of one job.
struct MapJobResult {
  MapJobReport report;
  MapObservations observations;                ///< the inliers (empty unless ok and not skipped)
  std::vector<ActiveFeature> tracks_at_clone;  ///< the job's, handed back
};

/// Cumulative counters of the worker.
struct MapWorkerStats {
  int64_t submitted = 0;
  int64_t dropped = 0;  ///< replaced (or discarded by Drain) before the worker started them
  int64_t evicted = 0;  ///< finished but pushed out of the result queue before TakeResults
};

class MapWorker {
 public:
  /// Takes ownership of the renderer (with its map loaded) and the
  /// descriptor; T_map_world is the session's alignment to the map;
  /// `calibration` the live camera's. Validates the options.
  static Result<std::unique_ptr<MapWorker>> Create(const MapWorkerOptions& options,
                                                   std::unique_ptr<Renderer> renderer,
                                                   std::unique_ptr<DescriptorExtractor> descriptor,
                                                   const Sim3d& T_map_world,
                                                   const CameraCalibration& calibration,
                                                   bool threaded);
  ~MapWorker();
  MapWorker(const MapWorker&) = delete;
  MapWorker& operator=(const MapWorker&) = delete;

  /// Threaded: queues the job (latest wins). Otherwise runs it now; its
  /// result is then the next TakeResults.
  void Submit(MapJob job);
  /// The results finished since the last call, oldest first.
  std::vector<MapJobResult> TakeResults();
  /// Discards a job not yet started, waits for the running one and returns
  /// every finished result (for orderly ends).
  std::vector<MapJobResult> Drain();

  MapWorkerStats stats() const;
  const MapWorkerOptions& options() const { return options_; }
  const Sim3d& T_map_world() const { return T_map_world_; }
  std::string renderer_name() const;
  std::string descriptor_name() const;

 private:
  MapWorker(const MapWorkerOptions& options, std::unique_ptr<Renderer> renderer,
            std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world,
            const CameraCalibration& calibration);

  Status Init(bool threaded);
  void WorkerLoop();
  /// Render + match (the worker thread, or the caller's without one).
  MapJobResult Run(MapJob job);
  void PushResult(MapJobResult result);  // with mu_ held

  MapWorkerOptions options_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<DescriptorExtractor> descriptor_;
  Sim3d T_map_world_;
  Sim3d T_world_map_;
  CameraCalibration calib_;
  Camera render_camera_;
  struct SuperRes;
  std::unique_ptr<SuperRes> superres_;

  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::unique_ptr<MapJob> pending_;  ///< waiting for the worker (queue of 1)
  bool busy_ = false;                ///< the worker is running a job
  std::deque<MapJobResult> done_;    ///< finished, not yet taken
  bool stop_ = false;
  MapWorkerStats stats_;
  std::thread worker_;
};

}  // namespace nerfvins::estimator
