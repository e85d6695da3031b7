#include "plugins/renderer_nerf/build_map.h"

#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/model_file.h"

namespace nerfvins::nerf {

std::string BuildReport::ToYaml() const {
  YAML::Emitter e;
  e << YAML::BeginMap;
  if (heldout.frames > 0) {
    e << YAML::Key << "psnr_heldout" << YAML::Value << heldout.psnr;
    e << YAML::Key << "ssim_heldout" << YAML::Value << heldout.ssim;
    e << YAML::Key << "heldout_render_ms" << YAML::Value << heldout.mean_render_ms;
  }
  e << YAML::Key << "ssim_mode" << YAML::Value
    << "per-channel RGB mean, 11x11 Gaussian sigma 1.5, valid region";
  e << YAML::Key << "heldout_frames" << YAML::Value << heldout.frames;
  e << YAML::Key << "train_frames" << YAML::Value << train_frames;
  e << YAML::Key << "train_seconds" << YAML::Value << train_seconds;
  e << YAML::Key << "iterations" << YAML::Value << iterations;
  e << YAML::Key << "stopped_by_time" << YAML::Value << stopped_by_time;
  e << YAML::Key << "preset" << YAML::Value << preset;
  e << YAML::Key << "occupied_fraction" << YAML::Value << occupied_fraction;
  e << YAML::Key << "final_batch_psnr" << YAML::Value << final_batch_psnr;
  e << YAML::Key << "eval_seconds" << YAML::Value << eval_seconds;
  e << YAML::Key << "model_file" << YAML::Value << model_file;
  e << YAML::Key << "model_bytes" << YAML::Value << model_bytes;
  e << YAML::EndMap;
  return e.c_str();
}

std::string BuildReport::BriefReport() const {
  char s[512];
  if (heldout.frames > 0)
    std::snprintf(
        s, sizeof(s),
        "nerf %s: %d iterations in %.1f s%s, held-out PSNR %.2f dB, SSIM %.4f on %d frames "
        "(%d training), occupancy %.1f%%, render %.1f ms",
        preset.c_str(), iterations, train_seconds, stopped_by_time ? " (time cap)" : "",
        heldout.psnr, heldout.ssim, heldout.frames, train_frames, 100 * occupied_fraction,
        heldout.mean_render_ms);
  else
    std::snprintf(s, sizeof(s),
                  "nerf %s: %d iterations in %.1f s%s, no held-out frames (%d training)",
                  preset.c_str(), iterations, train_seconds, stopped_by_time ? " (time cap)" : "",
                  train_frames);
  return s;
}

Result<BuildReport> BuildNerfMap(const std::string& map_dir, const NerfOptions& options,
                                 const ProgressFn& progress) {
  NV_RETURN_IF_ERROR(options.Validate());
  std::error_code ec;
  if (!std::filesystem::is_directory(map_dir, ec))
    return NotFoundError("map folder '" + map_dir + "' does not exist");
  if (progress && !progress(0.0, "loading keyframes"))
    return Status(StatusCode::kCancelled, "cancelled");
  NV_ASSIGN_OR_RETURN(KeyframeSet keyframes, LoadKeyframes(map_dir, true));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<Trainer> trainer, Trainer::Create(options, &keyframes));
  if (options.train.progress)
    std::fprintf(stderr,
                 "[nerf] %zu keyframes (%zu training, %zu held out), %s, preset %s, %d threads\n",
                 keyframes.frames.size(), trainer->train_frames().size(),
                 trainer->heldout_frames().size(), trainer->field().space.ToString().c_str(),
                 options.preset.c_str(), trainer->pool()->num_threads());
  NV_RETURN_IF_ERROR(trainer->Run(progress));

  BuildReport report;
  report.preset = options.preset;
  report.iterations = trainer->stats().iteration;
  report.train_seconds = trainer->train_seconds();
  report.stopped_by_time = trainer->stopped_by_time();
  report.train_frames = static_cast<int>(trainer->train_frames().size());
  report.occupied_fraction = trainer->field().occupancy.occupied_fraction();
  report.final_batch_psnr = trainer->stats().psnr;

  if (progress && !progress(0.96, "evaluating held-out keyframes"))
    return Status(StatusCode::kCancelled, "cancelled");
  std::vector<int> eval_frames = trainer->heldout_frames();
  if (options.train.eval_max_frames > 0 &&
      static_cast<int>(eval_frames.size()) > options.train.eval_max_frames) {
    std::vector<int> sub;
    const double step = double(eval_frames.size()) / options.train.eval_max_frames;
    for (int i = 0; i < options.train.eval_max_frames; ++i)
      sub.push_back(eval_frames[static_cast<size_t>(i * step)]);
    eval_frames = sub;
  }
  const auto t0 = std::chrono::steady_clock::now();
  // Evaluate exactly what a loaded model renders (half-precision tables).
  trainer->field().model.grid().MakeHalfTables();
  NV_ASSIGN_OR_RETURN(report.heldout,
                      EvaluateField(trainer->field(), keyframes, eval_frames, options.render,
                                    trainer->pool(), options.train.eval_output_dir));
  report.eval_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string model_path = (std::filesystem::path(map_dir) / kModelFileName).string();
  NV_RETURN_IF_ERROR(SaveField(trainer->field(), model_path));
  report.model_file = kModelFileName;
  report.model_bytes = std::filesystem::file_size(model_path, ec);
  if (options.train.progress) std::fprintf(stderr, "[nerf] %s\n", report.BriefReport().c_str());
  if (progress) progress(1.0, report.BriefReport());
  return report;
}

}  // namespace nerfvins::nerf
