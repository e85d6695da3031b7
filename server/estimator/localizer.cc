#include "server/estimator/localizer.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::estimator {

Status MapPipelineOptions::Validate(const std::string& p) const {
  if (!(every_n_frames >= 1)) {
    return InvalidArgumentError(p + ".every_n_frames must be >= 1, got " +
                                std::to_string(every_n_frames));
  }
  if (descriptor.empty())
    return InvalidArgumentError(p + ".descriptor must name a descriptor plugin");
  NV_RETURN_IF_ERROR(worker.Validate(p));
  return update.Validate(p);
}

Status LoadMapPipelineOptions(YamlReader* r, MapPipelineOptions* o) {
  NV_RETURN_IF_ERROR(ReadMapWorkerOptions(r, &o->worker));
  NV_RETURN_IF_ERROR(r->Get("every_n_frames", &o->every_n_frames));
  NV_RETURN_IF_ERROR(r->Get("descriptor", &o->descriptor));
  if (r->Has("descriptor_config")) {
    const YAML::Node dc = r->Raw("descriptor_config");
    if (dc.IsScalar()) {
      o->descriptor_config = dc.as<std::string>();
    } else if (dc.IsMap()) {
      YAML::Emitter em;
      em << dc;
      o->descriptor_config = em.c_str();
    } else if (!dc.IsNull()) {
      return InvalidArgumentError(r->KeyPath("descriptor_config") +
                                  " must be a mapping or a YAML string");
    }
  }
  NV_RETURN_IF_ERROR(ReadMapUpdateOptions(r, &o->update));
  NV_RETURN_IF_ERROR(r->Get("synchronous", &o->synchronous));
  NV_RETURN_IF_ERROR(r->Finish());
  return o->Validate(r->path());
}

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
    Status s = LoadMapPipelineOptions(&r, &out.map);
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
                            const std::optional<Sim3d>& T_map_world) {
  if (has_map()) return FailedPreconditionError("map updates are already enabled");
  if (!renderer) return InvalidArgumentError("map: no renderer");
  if (!descriptor) return InvalidArgumentError("map: no descriptor");
  NV_RETURN_IF_ERROR(estimator_->EnableMapUpdate(options_.map.update));
  pending_renderer_ = std::move(renderer);
  pending_descriptor_ = std::move(descriptor);
  if (T_map_world) return AlignMap(*T_map_world);
  return Status::Ok();
}

Status Localizer::AlignMap(const Sim3d& T_map_world) {
  if (worker_) return FailedPreconditionError("the map is already aligned");
  if (!pending_renderer_) return FailedPreconditionError("no map is enabled (EnableMap)");
  NV_ASSIGN_OR_RETURN(worker_, MapWorker::Create(options_.map.worker, std::move(pending_renderer_),
                                                 std::move(pending_descriptor_), T_map_world,
                                                 estimator_->calibration(),
                                                 /*threaded=*/!options_.map.synchronous));
  return Status::Ok();
}

std::optional<Sim3d> Localizer::T_map_world() const {
  if (!worker_) return std::nullopt;
  return worker_->T_map_world();
}

MapStats Localizer::map_stats() const {
  MapStats s = stats_;
  if (worker_) {
    const MapWorkerStats w = worker_->stats();
    s.submitted = w.submitted;
    s.dropped = w.dropped;
    s.stale += w.evicted;
  }
  return s;
}

MapJobReport Localizer::Apply(MapJobResult* r) {
  MapJobReport rep = std::move(r->report);
  ++stats_.completed;
  if (!rep.ok) {
    ++stats_.failed;
  } else if (rep.skipped) {
    ++stats_.skipped;
  } else if (!estimator_->HasClone(rep.clone_t_ns)) {
    ++stats_.stale;
    rep.message = "clone left the window before the result arrived";
  } else {
    const auto t0 = std::chrono::steady_clock::now();
    Result<MapUpdateReport> u =
        estimator_->ApplyMapObservations(r->observations, r->tracks_at_clone);
    rep.update_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!u.ok()) {
      rep.message = "filter rejected the map update: " + u.status().ToString();
    } else {
      rep.update = *u;
      if (!u->message.empty()) rep.message = u->message;
      if (u->applied()) {
        rep.applied = true;
        ++stats_.applied;
        stats_.matches += rep.matches;
        stats_.inliers += rep.inliers;
      }
    }
  }
  return rep;
}

Result<LocalizerOutput> Localizer::AddImage(int64_t t_ns, const cv::Mat& image) {
  // The one conversion to grey of this image: the front end and the map job
  // share it.
  cv::Mat grey = image;
  if (image.type() == CV_8UC3 && !image.empty()) {
    try {
      cv::cvtColor(image, grey, cv::COLOR_RGB2GRAY);
    } catch (const cv::Exception& e) {
      return InternalError("image at " + std::to_string(t_ns) + " ns: " + e.what());
    }
  }
  NV_ASSIGN_OR_RETURN(const ImageReport report, estimator_->ProcessImage(t_ns, grey));
  LocalizerOutput out;
  if (worker_) {
    const bool due = (frame_counter_++ % options_.map.every_n_frames) == 0;
    // Apply what the worker finished, on the images that submit the next job
    // (every image when every_n_frames is 1): the map work of the estimator
    // thread is batched onto one image in every_n_frames and the others run at
    // the VIO-only cost. A result waits at most every_n_frames - 1 images; its
    // clone is still in the window unless that exceeds it (then it is stale).
    if (due) {
      for (MapJobResult& r : worker_->TakeResults()) out.map_jobs.push_back(Apply(&r));
      if (estimator_->initialized() && estimator_->tracking_state() == TrackingState::kTracking) {
        Result<SE3d> T_world_cam = estimator_->CloneCameraPose(t_ns);
        if (T_world_cam.ok()) {  // not cloned: e.g. a ZUPT image
          MapJob job;
          job.clone_t_ns = t_ns;
          job.T_world_cam = *T_world_cam;
          // The job outlives this call on the worker thread: it must not share
          // the caller's buffer (a grey input is that buffer).
          job.grey = (grey.data == image.data && !options_.map.synchronous) ? grey.clone() : grey;
          if (Tracker* tr = estimator_->tracker()) job.tracks_at_clone = tr->ActiveFeatures();
          worker_->Submit(std::move(job));
          if (options_.map.synchronous) {
            for (MapJobResult& r : worker_->TakeResults()) out.map_jobs.push_back(Apply(&r));
          }
        }
      }
    }
    for (const MapJobReport& j : out.map_jobs) {
      if (j.applied) out.map_matches += j.inliers;
    }
  }
  out.estimate = estimator_->Output(report);
  return out;
}

Result<std::vector<MapJobReport>> Localizer::Finish() {
  std::vector<MapJobReport> reports;
  if (!worker_) return reports;
  for (MapJobResult& r : worker_->Drain()) reports.push_back(Apply(&r));
  return reports;
}

}  // namespace nerfvins::estimator
