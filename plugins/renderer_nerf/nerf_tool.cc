#include "plugins/renderer_nerf/nerf_tool.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/build_map.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/image_metrics.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/llff.h"
#include "plugins/renderer_nerf/model_file.h"

namespace nerfvins::nerf {

namespace fs = std::filesystem;

Result<std::string> ComposeConfigYaml(const std::string& config_file,
                                      const std::vector<std::string>& overrides) {
  YAML::Node root(YAML::NodeType::Map);
  if (!config_file.empty()) {
    try {
      root = YAML::LoadFile(config_file);
    } catch (const YAML::Exception& e) {
      return InvalidArgumentError(config_file + ": " + e.what());
    }
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
    if (!root.IsMap())
      return InvalidArgumentError(config_file + ": expected a mapping at the top level");
  }
  for (const std::string& kv : overrides) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0)
      return InvalidArgumentError("--set '" + kv + "': expected key.path=value");
    std::vector<std::string> keys;
    std::stringstream ss(kv.substr(0, eq));
    for (std::string k; std::getline(ss, k, '.');) keys.push_back(k);
    YAML::Node value;
    try {
      value = YAML::Load(kv.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      return InvalidArgumentError("--set '" + kv + "': bad value: " + e.what());
    }
    // Walk/create the nested maps (yaml-cpp nodes are references).
    std::vector<YAML::Node> chain{root};
    for (size_t i = 0; i + 1 < keys.size(); ++i) {
      YAML::Node child = chain.back()[keys[i]];
      if (!child.IsMap()) {
        chain.back()[keys[i]] = YAML::Node(YAML::NodeType::Map);
        child = chain.back()[keys[i]];
      }
      chain.push_back(child);
    }
    chain.back()[keys.back()] = value;
  }
  YAML::Emitter e;
  e << root;
  return std::string(e.c_str());
}

Status RunSynth(const SynthToolOptions& o) {
  if (o.out_dir.empty()) return InvalidArgumentError("--out is required");
  NV_RETURN_IF_ERROR(WriteSyntheticMap(o.out_dir, o.scene));
  std::printf("wrote %d synthetic keyframes (%dx%d) to %s\n", o.scene.frames, o.scene.width,
              o.scene.height, o.out_dir.c_str());
  return Status::Ok();
}

Status RunLlffConvert(const LlffToolOptions& o) {
  if (o.input_dir.empty() || o.out_dir.empty())
    return InvalidArgumentError("--in and --out are required");
  LlffConvertOptions c;
  c.input_dir = o.input_dir;
  c.image_subdir = o.image_subdir;
  c.output_dir = o.out_dir;
  NV_ASSIGN_OR_RETURN(LlffConvertResult r, ConvertLlff(c));
  std::printf(
      "wrote %d LLFF keyframes (%dx%d) to %s; depth bounds %.3f .. %.3f (suggest scene.ndc_near: "
      "%.3f)\n",
      r.frames, r.width, r.height, o.out_dir.c_str(), r.near_min, r.far_max, 0.75 * r.near_min);
  return Status::Ok();
}

Status RunTrain(const TrainToolOptions& o) {
  if (o.map_dir.empty()) return InvalidArgumentError("--map is required");
  NV_ASSIGN_OR_RETURN(std::string yaml, ComposeConfigYaml(o.config_file, o.overrides));
  auto base = PresetOptions("default");
  NV_ASSIGN_OR_RETURN(NerfOptions options, ParseNerfOptions(yaml, *base, "train config"));
  NV_ASSIGN_OR_RETURN(BuildReport report, BuildNerfMap(o.map_dir, options, nullptr));
  const std::string metrics = report.ToYaml();
  std::printf("%s\n", metrics.c_str());
  if (!o.metrics_out.empty()) {
    std::ofstream out(o.metrics_out);
    out << metrics << "\n";
    if (!out) return InternalError("cannot write '" + o.metrics_out + "'");
  }
  return Status::Ok();
}

Status RunRender(const RenderToolOptions& o) {
  if (o.map_dir.empty()) return InvalidArgumentError("--map is required");
  NV_ASSIGN_OR_RETURN(std::string yaml, ComposeConfigYaml(o.config_file, o.overrides));
  auto base = PresetOptions("default");
  NV_ASSIGN_OR_RETURN(NerfOptions options, ParseNerfOptions(yaml, *base, "render config"));
  NV_ASSIGN_OR_RETURN(NerfField field, LoadField((fs::path(o.map_dir) / kModelFileName).string()));
  if (options.render.occupancy_threshold > 0)
    field.ApplyOccupancyThreshold(options.render.occupancy_threshold);
  NV_ASSIGN_OR_RETURN(KeyframeSet kf, LoadKeyframes(o.map_dir, true));
  ThreadPool pool(options.threads);
  FieldRenderer renderer(&pool);
  const bool baked_mode = options.render.mode == "baked";
  std::printf("occupancy %.2f%% of %d^3, %d threads, mode %s\n",
              100 * field.occupancy.occupied_fraction(), field.occupancy.resolution(),
              pool.num_threads(), options.render.mode.c_str());
  std::optional<BakedField> baked;
  if (baked_mode) {
    NV_ASSIGN_OR_RETURN(
        BakedField b,
        BakedField::Bake(field, options.render.bake_subdivision, options.render.bake_min_alpha,
                         options.render.step_scale, &pool, options.render.bake_max_mb));
    baked = std::move(b);
    const BakeStats& bs = baked->stats();
    std::printf(
        "baked %d of %d occupied cells (%d after the pre-pass) x %d^3 voxels: %.1f MB in %.2f s\n",
        bs.bricks, bs.cells_in, bs.cells_baked, bs.subdivision, bs.bytes / 1048576.0, bs.seconds);
  }
  if (!o.out_dir.empty()) fs::create_directories(o.out_dir);
  std::vector<double> walls;
  RenderTiming sum;
  int count = 0;
  double psnr = 0, ssim = 0, psnr_exact = 0, ssim_exact = 0, psnr_vs_exact = 0;
  const int every = std::max(1, options.train.holdout_every);
  int render_w = 0, render_h = 0;
  for (size_t i = 0; i < kf.frames.size() && count < o.max_frames; i += every) {
    const Keyframe& f = kf.frames[i];
    const Camera cam = o.scale == 1.0 ? f.camera : f.camera.Scaled(o.scale);
    render_w = cam.width();
    render_h = cam.height();
    RenderedImage img;
    for (int r = 0; r < o.repeat; ++r) {
      RenderTiming t;
      if (baked) {
        NV_RETURN_IF_ERROR(
            renderer.RenderBaked(*baked, f.T_map_cam, cam, options.render, &img, &t));
      } else {
        NV_RETURN_IF_ERROR(renderer.Render(field, f.T_map_cam, cam, options.render, &img, &t));
      }
      if (r == 0 && o.repeat > 1) continue;  // warm-up (bearing table)
      walls.push_back(t.wall_ms);
      sum.march_ms += t.march_ms;
      sum.encode_ms += t.encode_ms;
      sum.density_mlp_ms += t.density_mlp_ms;
      sum.color_mlp_ms += t.color_mlp_ms;
      sum.composite_ms += t.composite_ms;
      sum.lookup_ms += t.lookup_ms;
      sum.rays += t.rays;
      sum.rays_hit += t.rays_hit;
      sum.density_samples += t.density_samples;
      sum.color_samples += t.color_samples;
      sum.rounds += t.rounds;
    }
    cv::Mat pred(img.height, img.width, CV_32FC3, img.rgb.data());
    if (o.scale == 1.0) {
      cv::Mat gt;
      f.rgb.convertTo(gt, CV_32FC3, 1.0 / 255.0);
      psnr += Psnr(pred, gt);
      ssim += Ssim(pred, gt);
      if (baked) {
        // The exact render of the same view: how close the bake is.
        RenderOptions exact = options.render;
        exact.mode = "exact";
        RenderedImage ref;
        NV_RETURN_IF_ERROR(renderer.Render(field, f.T_map_cam, cam, exact, &ref));
        cv::Mat ref_mat(ref.height, ref.width, CV_32FC3, ref.rgb.data());
        psnr_exact += Psnr(ref_mat, gt);
        ssim_exact += Ssim(ref_mat, gt);
        psnr_vs_exact += Psnr(pred, ref_mat);
      }
    }
    if (!o.out_dir.empty()) {
      cv::Mat out8, bgr, depth8;
      pred.convertTo(out8, CV_8UC3, 255.0);
      cv::cvtColor(out8, bgr, cv::COLOR_RGB2BGR);
      char name[64];
      std::snprintf(name, sizeof(name), "render_%06d.png", f.index);
      cv::imwrite((fs::path(o.out_dir) / name).string(), bgr);
      cv::Mat depth(img.height, img.width, CV_32F, img.depth.data());
      double mx;
      cv::minMaxLoc(depth, nullptr, &mx);
      depth.convertTo(depth8, CV_8U, mx > 0 ? 255.0 / mx : 1.0);
      std::snprintf(name, sizeof(name), "depth_%06d.png", f.index);
      cv::imwrite((fs::path(o.out_dir) / name).string(), depth8);
    }
    ++count;
  }
  if (walls.empty()) return InvalidArgumentError("no frames rendered");
  std::sort(walls.begin(), walls.end());
  const double n = static_cast<double>(walls.size());
  std::printf("%d frames x %d renders at %dx%d: median %.2f ms, min %.2f ms (wall)\n", count,
              std::max(1, o.repeat - 1), render_w, render_h, walls[walls.size() / 2],
              walls.front());
  std::printf(
      "per render (cpu ms): march %.2f encode %.2f density %.2f colour %.2f composite %.2f baked "
      "%.2f | "
      "samples/hit ray %.2f density %.2f colour | rays hit %.1f%%\n",
      sum.march_ms / n, sum.encode_ms / n, sum.density_mlp_ms / n, sum.color_mlp_ms / n,
      sum.composite_ms / n, sum.lookup_ms / n,
      double(sum.density_samples) / std::max<int64_t>(1, sum.rays_hit),
      double(sum.color_samples) / std::max<int64_t>(1, sum.rays_hit),
      100.0 * sum.rays_hit / std::max<int64_t>(1, sum.rays));
  if (o.scale == 1.0) {
    std::printf("PSNR vs keyframes (every %d-th): %.2f dB, SSIM %.4f\n", every, psnr / count,
                ssim / count);
    if (baked)
      std::printf(
          "exact render: PSNR vs keyframes %.2f dB, SSIM %.4f; baked vs exact: PSNR %.2f dB\n",
          psnr_exact / count, ssim_exact / count, psnr_vs_exact / count);
  }
  return Status::Ok();
}

}  // namespace nerfvins::nerf
