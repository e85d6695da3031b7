#include "server/estimator/localizer.h"

#include <fstream>
#include <sstream>

#include "server/util/yaml_reader.h"

namespace nerfvins::estimator {

Status LocalizerOptions::Validate() const {
  NV_RETURN_IF_ERROR(estimator.Validate());
  return map.Validate("map");
}

Result<LocalizerOptions> LoadLocalizerOptionsFromString(const std::string& yaml,
                                                        const std::string& origin) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(yaml, origin));
  LocalizerOptions out;
  if (root.IsMap() && root["map"].IsDefined()) {
    YamlReader r(root["map"], "map");
    Status s = LoadMapUpdaterOptions(&r, &out.map);
    if (!s.ok()) return s.WithContext(origin);
    root.remove("map");
  }
  // The rest is the estimator's: hand it back as text to its own loader.
  std::string rest;
  if (root.IsMap() && root.size() > 0) {
    YAML::Emitter em;
    em << root;
    rest = em.c_str();
  }
  NV_ASSIGN_OR_RETURN(out.estimator, LoadEstimatorOptionsFromString(rest, origin));
  return out;
}

Result<LocalizerOptions> LoadLocalizerOptions(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open estimator preset '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return LoadLocalizerOptionsFromString(ss.str(), path);
}

Result<std::unique_ptr<Localizer>> Localizer::Create(const LocalizerOptions& options,
                                                     const CameraCalibration& calibration,
                                                     const ImuNoise& noise) {
  NV_RETURN_IF_ERROR(options.Validate());
  NV_ASSIGN_OR_RETURN(std::unique_ptr<Estimator> est,
                      Estimator::Create(options.estimator, calibration, noise));
  return std::unique_ptr<Localizer>(new Localizer(options, std::move(est)));
}

Status Localizer::EnableMap(std::unique_ptr<Renderer> renderer,
                            std::unique_ptr<DescriptorExtractor> descriptor,
                            const Sim3d& T_map_world) {
  if (map_) return FailedPreconditionError("map updates are already enabled");
  NV_ASSIGN_OR_RETURN(map_, MapUpdater::Create(options_.map, std::move(renderer), std::move(descriptor),
                                               T_map_world, estimator_->calibration()));
  return Status::Ok();
}

Result<LocalizerOutput> Localizer::AddImage(int64_t t_ns, const cv::Mat& image) {
  LocalizerOutput out;
  NV_ASSIGN_OR_RETURN(out.estimate, estimator_->AddImage(t_ns, image));
  if (map_) {
    NV_ASSIGN_OR_RETURN(out.map_jobs, map_->OnFrame(estimator_.get(), t_ns, image));
    for (const MapJobReport& j : out.map_jobs) {
      if (j.applied) out.map_matches += j.inliers;
    }
    // Report the pose with the map updates just applied (in synchronous
    // mode: this image's own).
    if (out.map_matches > 0) estimator_->RefreshOutput(&out.estimate);
  }
  return out;
}

Result<std::vector<MapJobReport>> Localizer::Finish() {
  if (!map_) return std::vector<MapJobReport>{};
  return map_->Flush(estimator_.get());
}

}  // namespace nerfvins::estimator
