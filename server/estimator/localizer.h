// Localizer: the per-session pipeline shared by `nerfvins-run` and the
// server — an Estimator (MSCKF VIO) plus, for map sessions, the NeRF-VINS
// MapUpdater. One caller at a time (the MapUpdater's worker is internal).
//
// Per image: Estimator::AddImage, then MapUpdater::OnFrame, which applies the
// map results that arrived since the previous image and submits this one.
// The pose of an image therefore includes the map updates finished before
// it (in synchronous mode: its own).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "server/estimator/estimator.h"
#include "server/estimator/map/map_updater.h"

namespace nerfvins::estimator {

/// Estimator options plus the `map:` section of a preset file.
struct LocalizerOptions {
  EstimatorOptions estimator;
  MapUpdaterOptions map;

  Status Validate() const;
};

/// A preset YAML: the EstimatorOptions keys at the top level and an optional
/// `map:` mapping (MapUpdaterOptions). `base: other.yaml` (relative to the
/// file's folder) loads that preset first; this file's keys then override it
/// (nested mappings merge key by key). Errors name the origin and key path.
Result<LocalizerOptions> LoadLocalizerOptionsFromString(const std::string& yaml,
                                                        const std::string& origin = "<string>");
Result<LocalizerOptions> LoadLocalizerOptions(const std::string& path);

/// Everything one image produced.
struct LocalizerOutput {
  EstimatorOutput estimate;
  /// Map jobs applied (or discarded) while processing this image.
  std::vector<MapJobReport> map_jobs;
  /// Map inliers fused into the filter in this call.
  int map_matches = 0;
};

class Localizer {
 public:
  static Result<std::unique_ptr<Localizer>> Create(const LocalizerOptions& options,
                                                   const CameraCalibration& calibration,
                                                   const ImuNoise& noise);

  /// Turns on map updates with a renderer (map loaded) and a descriptor.
  Status EnableMap(std::unique_ptr<Renderer> renderer,
                   std::unique_ptr<DescriptorExtractor> descriptor, const Sim3d& T_map_world);

  Status AddImu(const ImuSample& sample) { return estimator_->AddImu(sample); }
  Status InitializeFromState(int64_t t_imu_ns, const ImuState& x, const Mat15* P = nullptr) {
    return estimator_->InitializeFromState(t_imu_ns, x, P);
  }
  Result<LocalizerOutput> AddImage(int64_t t_ns, const cv::Mat& image);
  /// Waits for the map job in flight and applies it (end of a sequence).
  Result<std::vector<MapJobReport>> Finish();

  Estimator& estimator() { return *estimator_; }
  const Estimator& estimator() const { return *estimator_; }
  /// nullptr for VIO-only sessions.
  MapUpdater* map() { return map_.get(); }
  const MapUpdater* map() const { return map_.get(); }
  const LocalizerOptions& options() const { return options_; }

 private:
  Localizer(const LocalizerOptions& options, std::unique_ptr<Estimator> estimator)
      : options_(options), estimator_(std::move(estimator)) {}

  LocalizerOptions options_;
  std::unique_ptr<Estimator> estimator_;
  std::unique_ptr<MapUpdater> map_;
};

}  // namespace nerfvins::estimator
