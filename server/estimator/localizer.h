// Localizer: the per-session pipeline shared by `nerfvins-run` and the
// server: an Estimator (MSCKF VIO with the map update of map_update.h) plus,
// for map sessions, the MapWorker that renders and matches (map/map_worker.h).
// One caller at a time (the worker's thread is internal). Sessions are opened
// by server/session/session_opener.h.
//
// The data path of one image (AddImage), all on the caller's thread but the
// render + match:
//   1. the image is converted to grey once (RGB input) and handed to the
//      estimator, whose front end checks it (Estimator::ProcessImage);
//   2. map sessions, on one image in every_n_frames: the results the worker
//      finished since are applied, each to the clone it was rendered for
//      (Estimator::ApplyMapObservations, with the KLT features the job
//      carried); a result whose clone left the window is stale;
//   3. then this image becomes a job: its clone's camera pose, the grey
//      image and the KLT features at the clone -> MapWorker::Submit (in
//      synchronous mode it runs inline and its result is applied at once);
//   4. the output is composed once, after those updates (Estimator::Output):
//      the pose of an image includes the map updates applied while
//      processing it (in synchronous mode: its own).
// Data moves one way: pose + image -> job -> observations -> the estimator.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "server/estimator/estimator.h"
#include "server/estimator/map/map_worker.h"
#include "server/estimator/map_update.h"

namespace nerfvins::estimator {

/// The `map:` section of a preset: the map pipeline of a session. In YAML
/// its keys are flat (`map: {baseline_m, render_scale, every_n_frames,
/// upsampler, fsrcnn_model, descriptor, descriptor_config, max_features,
/// matcher: {...}, epipolar: {...}, ransac_fallback, ransac: {...},
/// min_inliers, sigma_px, sigma_align_rot_deg, sigma_align_pos_m,
/// nominal_depth_m, mode, sigma_depth_rel, track_association_px,
/// track_offset_rel_sigma, move_onto_track, live_sigma_px,
/// keypoint_scale_noise, synchronous}`); each key belongs to one of the parts below.
struct MapPipelineOptions {
  /// Submit a render for every n-th image at most (1 = every image when the
  /// renderer keeps up; later images replace an unstarted job). Range >= 1.
  int every_n_frames = 1;
  /// Do render + match inline on the calling thread (deterministic replays).
  bool synchronous = false;
  /// Descriptor plugin of map sessions, by name ("orb", "akaze", "brisk",
  /// "kaze", "sift", "xfeat", or a path): the preset's choice, used unless
  /// the map or an explicit override names another
  /// (server/session/session_opener.h, ChooseMapPlugins).
  std::string descriptor = "orb";
  /// The configuration of `descriptor` (YAML text; "" = its defaults); it
  /// applies to that descriptor only. In YAML files it may be written as a
  /// nested mapping.
  std::string descriptor_config;
  /// Render + match (the worker).
  MapWorkerOptions worker;
  /// The measurement models (the estimator).
  MapUpdateOptions update;

  Status Validate(const std::string& prefix = "map") const;
};

/// Reads MapPipelineOptions from the `map:` mapping (keys as above; unknown
/// keys are errors naming their path), then validates.
Status LoadMapPipelineOptions(YamlReader* reader, MapPipelineOptions* options);

/// Estimator options plus the `map:` section of a preset file.
struct LocalizerOptions {
  EstimatorOptions estimator;
  MapPipelineOptions map;

  Status Validate() const;
};

/// A preset YAML: the EstimatorOptions keys at the top level and an optional
/// `map:` mapping (MapPipelineOptions). `base: other.yaml` (relative to the
/// file's folder) loads that preset first; this file's keys then override it
/// (nested mappings merge key by key). Errors name the origin and key path.
Result<LocalizerOptions> LoadLocalizerOptionsFromString(const std::string& yaml,
                                                        const std::string& origin = "<string>");
Result<LocalizerOptions> LoadLocalizerOptions(const std::string& path);

/// Everything one image produced.
struct LocalizerOutput {
  /// The estimate after this image and the map updates applied with it.
  EstimatorOutput estimate;
  /// Map jobs applied (or discarded) while processing this image.
  std::vector<MapJobReport> map_jobs;
  /// Map inliers fused into the filter in this call.
  int map_matches = 0;
};

/// Cumulative map counters of a session.
struct MapStats {
  int64_t submitted = 0;
  int64_t dropped = 0;    ///< replaced before the worker started them
  int64_t completed = 0;  ///< results taken from the worker (ok or not)
  int64_t failed = 0;     ///< renderer/descriptor/matcher errors
  int64_t skipped = 0;    ///< too few inliers
  int64_t stale = 0;      ///< the clone left the window before the result (or evicted)
  int64_t applied = 0;    ///< reached the filter
  int64_t matches = 0;    ///< sum over applied jobs
  int64_t inliers = 0;
};

class Localizer {
 public:
  static Result<std::unique_ptr<Localizer>> Create(const LocalizerOptions& options,
                                                   const CameraCalibration& calibration,
                                                   const ImuNoise& noise);

  /// Turns on map updates with a renderer (map loaded) and a descriptor. With
  /// T_map_world the worker starts now; without, the plugins wait for
  /// AlignMap (e.g. an alignment found once the estimator has a pose).
  Status EnableMap(std::unique_ptr<Renderer> renderer,
                   std::unique_ptr<DescriptorExtractor> descriptor,
                   const std::optional<Sim3d>& T_map_world);
  /// Starts the map update of a session whose map is enabled but not aligned.
  Status AlignMap(const Sim3d& T_map_world);

  Status AddImu(const ImuSample& sample) { return estimator_->AddImu(sample); }
  Status InitializeFromState(int64_t t_imu_ns, const ImuState& x, const Mat15* P = nullptr) {
    return estimator_->InitializeFromState(t_imu_ns, x, P);
  }
  /// One image (CV_8UC1, or CV_8UC3 RGB, of the calibration's size): the
  /// data path of the file comment.
  Result<LocalizerOutput> AddImage(int64_t t_ns, const cv::Mat& image);
  /// Waits for the map job in flight and applies it (end of a sequence).
  Result<std::vector<MapJobReport>> Finish();

  Estimator& estimator() { return *estimator_; }
  const Estimator& estimator() const { return *estimator_; }
  const LocalizerOptions& options() const { return options_; }
  /// A map was enabled (aligned or not).
  bool has_map() const { return worker_ != nullptr || pending_renderer_ != nullptr; }
  /// The map update runs (the worker exists).
  bool map_aligned() const { return worker_ != nullptr; }
  /// T_map_world of an aligned map session.
  std::optional<Sim3d> T_map_world() const;
  /// Zeros for VIO-only sessions.
  MapStats map_stats() const;

 private:
  Localizer(const LocalizerOptions& options, std::unique_ptr<Estimator> estimator)
      : options_(options), estimator_(std::move(estimator)) {}
  /// Applies one worker result to the estimator (this thread).
  MapJobReport Apply(MapJobResult* result);

  LocalizerOptions options_;
  std::unique_ptr<Estimator> estimator_;
  std::unique_ptr<MapWorker> worker_;
  std::unique_ptr<Renderer> pending_renderer_;  ///< enabled, not aligned
  std::unique_ptr<DescriptorExtractor> pending_descriptor_;
  int64_t frame_counter_ = 0;
  MapStats stats_;  ///< the localizer's counters (the worker keeps its own)
};

}  // namespace nerfvins::estimator
