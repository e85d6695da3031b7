#include "server/estimator/localizer.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::estimator {

Status LocalizerOptions::Validate() const {
  NV_RETURN_IF_ERROR(estimator.Validate());
  return map.Validate("map");
}

namespace {

/// Deep merge: the keys of `over` replace those of `base`; nested mappings
/// merge key by key, anything else (scalars, sequences) is replaced whole.
YAML::Node MergeYaml(const YAML::Node& base, const YAML::Node& over) {
  if (!base.IsMap() || !over.IsMap()) return YAML::Clone(over);
  YAML::Node out = YAML::Clone(base);
  for (const auto& kv : over) {
    const std::string key = kv.first.as<std::string>();
    if (out[key].IsDefined() && out[key].IsMap() && kv.second.IsMap()) {
      out[key] = MergeYaml(out[key], kv.second);
    } else {
      out[key] = YAML::Clone(kv.second);
    }
  }
  return out;
}

/// Resolves `base: <file>` chains (relative to the including file's folder;
/// strings only, no cycles, depth <= 8).
Result<YAML::Node> ResolveBase(YAML::Node root, const std::string& origin, int depth) {
  if (!root.IsMap() || !root["base"].IsDefined()) return root;
  if (depth >= 8)
    return InvalidArgumentError(origin + ": base: presets nest deeper than 8 (a cycle?)");
  if (!root["base"].IsScalar()) return InvalidArgumentError(origin + ": base must be a file name");
  std::filesystem::path base_path = root["base"].as<std::string>();
  if (base_path.is_relative()) {
    const std::filesystem::path dir = std::filesystem::path(origin).parent_path();
    base_path = dir / base_path;
  }
  std::ifstream in(base_path);
  if (!in) return NotFoundError(origin + ": base: cannot open '" + base_path.string() + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  NV_ASSIGN_OR_RETURN(YAML::Node base, YamlReader::ParseString(ss.str(), base_path.string()));
  NV_ASSIGN_OR_RETURN(base, ResolveBase(base, base_path.string(), depth + 1));
  root.remove("base");
  if (base.IsNull()) return root;
  if (!base.IsMap())
    return InvalidArgumentError(base_path.string() + ": a preset must be a mapping");
  return MergeYaml(base, root);
}

}  // namespace

Result<LocalizerOptions> LoadLocalizerOptionsFromString(const std::string& yaml,
                                                        const std::string& origin) {
  NV_ASSIGN_OR_RETURN(YAML::Node parsed, YamlReader::ParseString(yaml, origin));
  NV_ASSIGN_OR_RETURN(YAML::Node root, ResolveBase(parsed, origin, 0));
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
  NV_ASSIGN_OR_RETURN(map_,
                      MapUpdater::Create(options_.map, std::move(renderer), std::move(descriptor),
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
