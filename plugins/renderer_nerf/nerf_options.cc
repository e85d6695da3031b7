#include "plugins/renderer_nerf/nerf_options.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::nerf {

namespace {

std::string Num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// Range checks that name the key path.
Status CheckRange(const std::string& key, double v, double lo, double hi, bool lo_open = false,
                  bool hi_open = false) {
  const bool ok_lo = lo_open ? v > lo : v >= lo;
  const bool ok_hi = hi_open ? v < hi : v <= hi;
  if (ok_lo && ok_hi && std::isfinite(v)) return Status::Ok();
  return InvalidArgumentError(key + " must be in " + (lo_open ? "(" : "[") + Num(lo) + ", " +
                              Num(hi) + (hi_open ? ")" : "]") + ", got " + Num(v));
}

// Reads a double-valued key into a field of another floating type.
Status GetDouble(YamlReader& r, const std::string& key, double* out) { return r.Get(key, out); }

Status ReadGrid(YamlReader& r, HashGridOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("levels", &o->levels));
  NV_RETURN_IF_ERROR(r.Get("features_per_level", &o->features_per_level));
  NV_RETURN_IF_ERROR(r.Get("log2_table_size", &o->log2_table_size));
  NV_RETURN_IF_ERROR(r.Get("base_resolution", &o->base_resolution));
  NV_RETURN_IF_ERROR(r.Get("max_resolution", &o->max_resolution));
  return r.Finish();
}

Status ReadModel(YamlReader& r, ModelOptions* o) {
  YamlReader grid;
  NV_RETURN_IF_ERROR(r.Child("grid", &grid));
  NV_RETURN_IF_ERROR(ReadGrid(grid, &o->grid));
  NV_RETURN_IF_ERROR(r.Get("hidden_width", &o->hidden_width));
  NV_RETURN_IF_ERROR(r.Get("geo_features", &o->geo_features));
  NV_RETURN_IF_ERROR(r.Get("color_hidden_layers", &o->color_hidden_layers));
  NV_RETURN_IF_ERROR(GetDouble(r, "density_logit_max", &o->density_logit_max));
  return r.Finish();
}

Status ReadScene(YamlReader& r, SceneOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("space", &o->space));
  NV_RETURN_IF_ERROR(r.Get("bounds_min", &o->bounds_min));
  NV_RETURN_IF_ERROR(r.Get("bounds_max", &o->bounds_max));
  NV_RETURN_IF_ERROR(r.Get("margin", &o->margin));
  NV_RETURN_IF_ERROR(r.Get("ndc_near", &o->ndc_near));
  NV_RETURN_IF_ERROR(r.Get("ndc_fov_scale", &o->ndc_fov_scale));
  return r.Finish();
}

Status ReadOccupancy(YamlReader& r, OccupancyOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("resolution", &o->resolution));
  NV_RETURN_IF_ERROR(r.Get("update_interval", &o->update_interval));
  NV_RETURN_IF_ERROR(r.Get("decay", &o->decay));
  NV_RETURN_IF_ERROR(r.Get("threshold", &o->threshold));
  NV_RETURN_IF_ERROR(r.Get("warmup_iterations", &o->warmup_iterations));
  NV_RETURN_IF_ERROR(r.Get("update_fraction", &o->update_fraction));
  NV_RETURN_IF_ERROR(r.Get("final_samples_per_cell", &o->final_samples_per_cell));
  return r.Finish();
}

Status ReadMarch(YamlReader& r, MarchOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("steps_per_diagonal", &o->steps_per_diagonal));
  NV_RETURN_IF_ERROR(r.Get("cone_angle", &o->cone_angle));
  NV_RETURN_IF_ERROR(r.Get("max_samples_per_ray", &o->max_samples_per_ray));
  return r.Finish();
}

Status ReadTrain(YamlReader& r, TrainOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("iterations", &o->iterations));
  NV_RETURN_IF_ERROR(r.Get("max_seconds", &o->max_seconds));
  NV_RETURN_IF_ERROR(r.Get("batch_samples", &o->batch_samples));
  NV_RETURN_IF_ERROR(r.Get("min_batch_rays", &o->min_batch_rays));
  NV_RETURN_IF_ERROR(r.Get("max_batch_rays", &o->max_batch_rays));
  NV_RETURN_IF_ERROR(r.Get("chunk_rays", &o->chunk_rays));
  NV_RETURN_IF_ERROR(r.Get("learning_rate", &o->learning_rate));
  NV_RETURN_IF_ERROR(r.Get("lr_decay_start", &o->lr_decay_start));
  NV_RETURN_IF_ERROR(r.Get("lr_final_factor", &o->lr_final_factor));
  NV_RETURN_IF_ERROR(r.Get("adam_beta1", &o->adam_beta1));
  NV_RETURN_IF_ERROR(r.Get("adam_beta2", &o->adam_beta2));
  NV_RETURN_IF_ERROR(r.Get("adam_eps", &o->adam_eps));
  NV_RETURN_IF_ERROR(r.Get("weight_decay", &o->weight_decay));
  NV_RETURN_IF_ERROR(r.Get("huber_delta", &o->huber_delta));
  NV_RETURN_IF_ERROR(r.Get("distortion_weight", &o->distortion_weight));
  NV_RETURN_IF_ERROR(r.Get("min_transmittance", &o->min_transmittance));
  NV_RETURN_IF_ERROR(r.Get("coarse_step_factor", &o->coarse_step_factor));
  NV_RETURN_IF_ERROR(r.Get("coarse_step_fraction", &o->coarse_step_fraction));
  NV_RETURN_IF_ERROR(r.Get("holdout_every", &o->holdout_every));
  NV_RETURN_IF_ERROR(r.Get("eval_max_frames", &o->eval_max_frames));
  NV_RETURN_IF_ERROR(r.Get("eval_output_dir", &o->eval_output_dir));
  NV_RETURN_IF_ERROR(r.Get("seed", &o->seed));
  NV_RETURN_IF_ERROR(r.Get("progress", &o->progress));
  return r.Finish();
}

Status ReadRender(YamlReader& r, RenderOptions* o) {
  NV_RETURN_IF_ERROR(r.Get("background", &o->background));
  NV_RETURN_IF_ERROR(r.Get("min_transmittance", &o->min_transmittance));
  NV_RETURN_IF_ERROR(r.Get("min_color_weight", &o->min_color_weight));
  NV_RETURN_IF_ERROR(r.Get("depth_mode", &o->depth_mode));
  NV_RETURN_IF_ERROR(r.Get("min_depth_opacity", &o->min_depth_opacity));
  NV_RETURN_IF_ERROR(r.Get("step_scale", &o->step_scale));
  NV_RETURN_IF_ERROR(r.Get("occupancy_threshold", &o->occupancy_threshold));
  NV_RETURN_IF_ERROR(r.Get("tile_rays", &o->tile_rays));
  NV_RETURN_IF_ERROR(r.Get("max_rounds_samples", &o->max_rounds_samples));
  NV_RETURN_IF_ERROR(r.Get("log_timing", &o->log_timing));
  NV_RETURN_IF_ERROR(r.Get("mode", &o->mode));
  NV_RETURN_IF_ERROR(r.Get("bake_subdivision", &o->bake_subdivision));
  NV_RETURN_IF_ERROR(r.Get("bake_min_alpha", &o->bake_min_alpha));
  NV_RETURN_IF_ERROR(r.Get("bake_max_mb", &o->bake_max_mb));
  return r.Finish();
}

Status ValidateModel(const ModelOptions& m, const std::string& p) {
  const HashGridOptions& g = m.grid;
  NV_RETURN_IF_ERROR(CheckRange(p + ".grid.levels", g.levels, 1, 32));
  if (g.features_per_level != 1 && g.features_per_level != 2 && g.features_per_level != 4 &&
      g.features_per_level != 8)
    return InvalidArgumentError(p + ".grid.features_per_level must be 1, 2, 4 or 8, got " +
                                std::to_string(g.features_per_level));
  NV_RETURN_IF_ERROR(CheckRange(p + ".grid.log2_table_size", g.log2_table_size, 10, 24));
  NV_RETURN_IF_ERROR(CheckRange(p + ".grid.base_resolution", g.base_resolution, 2, 4096));
  NV_RETURN_IF_ERROR(
      CheckRange(p + ".grid.max_resolution", g.max_resolution, g.base_resolution, 65536));
  NV_RETURN_IF_ERROR(CheckRange(p + ".hidden_width", m.hidden_width, 8, 256));
  if (m.hidden_width % 4 != 0)
    return InvalidArgumentError(p + ".hidden_width must be a multiple of 4, got " +
                                std::to_string(m.hidden_width));
  NV_RETURN_IF_ERROR(CheckRange(p + ".geo_features", m.geo_features, 1, 64));
  NV_RETURN_IF_ERROR(CheckRange(p + ".color_hidden_layers", m.color_hidden_layers, 1, 4));
  NV_RETURN_IF_ERROR(CheckRange(p + ".density_logit_max", m.density_logit_max, 0, 30, true));
  return Status::Ok();
}

Status ValidateMarch(const MarchOptions& m, const std::string& p) {
  NV_RETURN_IF_ERROR(CheckRange(p + ".steps_per_diagonal", m.steps_per_diagonal, 16, 8192));
  NV_RETURN_IF_ERROR(CheckRange(p + ".cone_angle", m.cone_angle, 0, 0.1));
  NV_RETURN_IF_ERROR(CheckRange(p + ".max_samples_per_ray", m.max_samples_per_ray, 1, 65536));
  return Status::Ok();
}

void EmitGrid(YAML::Emitter& e, const ModelOptions& m) {
  e << YAML::Key << "grid" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "levels" << YAML::Value << m.grid.levels;
  e << YAML::Key << "features_per_level" << YAML::Value << m.grid.features_per_level;
  e << YAML::Key << "log2_table_size" << YAML::Value << m.grid.log2_table_size;
  e << YAML::Key << "base_resolution" << YAML::Value << m.grid.base_resolution;
  e << YAML::Key << "max_resolution" << YAML::Value << m.grid.max_resolution;
  e << YAML::EndMap;
}

}  // namespace

Status NerfOptions::Validate() const {
  if (preset != "demo" && preset != "default" && preset != "quality")
    return InvalidArgumentError("preset must be one of demo, default, quality, got '" + preset +
                                "'");
  NV_RETURN_IF_ERROR(CheckRange("threads", threads, 0, 256));
  NV_RETURN_IF_ERROR(ValidateModel(model, "model"));

  if (scene.space != "aabb" && scene.space != "ndc")
    return InvalidArgumentError("scene.space must be 'aabb' or 'ndc', got '" + scene.space + "'");
  if (scene.bounds_min.size() != scene.bounds_max.size() ||
      (!scene.bounds_min.empty() && scene.bounds_min.size() != 3))
    return InvalidArgumentError(
        "scene.bounds_min and scene.bounds_max must both be absent or both be lists of 3 numbers");
  for (size_t i = 0; i < scene.bounds_min.size(); ++i)
    if (!(scene.bounds_max[i] > scene.bounds_min[i]))
      return InvalidArgumentError("scene.bounds_max[" + std::to_string(i) +
                                  "] must be > scene.bounds_min[" + std::to_string(i) + "], got " +
                                  Num(scene.bounds_max[i]) + " <= " + Num(scene.bounds_min[i]));
  NV_RETURN_IF_ERROR(CheckRange("scene.margin", scene.margin, 0, 1e6));
  if (scene.space == "ndc" && !(scene.ndc_near > 0))
    return InvalidArgumentError("scene.ndc_near must be > 0 when scene.space is 'ndc', got " +
                                Num(scene.ndc_near));
  NV_RETURN_IF_ERROR(CheckRange("scene.ndc_near", scene.ndc_near, 0, 1e6));
  NV_RETURN_IF_ERROR(CheckRange("scene.ndc_fov_scale", scene.ndc_fov_scale, 1, 4));

  const OccupancyOptions& o = occupancy;
  NV_RETURN_IF_ERROR(CheckRange("occupancy.resolution", o.resolution, 16, 512));
  if (o.resolution % 8 != 0)
    return InvalidArgumentError("occupancy.resolution must be a multiple of 8, got " +
                                std::to_string(o.resolution));
  NV_RETURN_IF_ERROR(CheckRange("occupancy.update_interval", o.update_interval, 1, 1e9));
  NV_RETURN_IF_ERROR(CheckRange("occupancy.decay", o.decay, 0, 1, true));
  NV_RETURN_IF_ERROR(CheckRange("occupancy.threshold", o.threshold, 0, 1, true, true));
  NV_RETURN_IF_ERROR(CheckRange("occupancy.warmup_iterations", o.warmup_iterations, 0, 1e9));
  NV_RETURN_IF_ERROR(CheckRange("occupancy.update_fraction", o.update_fraction, 0, 1, true));
  NV_RETURN_IF_ERROR(
      CheckRange("occupancy.final_samples_per_cell", o.final_samples_per_cell, 0, 64));

  NV_RETURN_IF_ERROR(ValidateMarch(march, "march"));

  const TrainOptions& t = train;
  NV_RETURN_IF_ERROR(CheckRange("train.iterations", t.iterations, 1, 1e9));
  NV_RETURN_IF_ERROR(CheckRange("train.max_seconds", t.max_seconds, 0, 1e9));
  NV_RETURN_IF_ERROR(CheckRange("train.batch_samples", t.batch_samples, 256, 1 << 24));
  NV_RETURN_IF_ERROR(CheckRange("train.min_batch_rays", t.min_batch_rays, 1, 1 << 20));
  NV_RETURN_IF_ERROR(
      CheckRange("train.max_batch_rays", t.max_batch_rays, t.min_batch_rays, 1 << 20));
  NV_RETURN_IF_ERROR(CheckRange("train.chunk_rays", t.chunk_rays, 1, 4096));
  NV_RETURN_IF_ERROR(CheckRange("train.learning_rate", t.learning_rate, 0, 10, true));
  NV_RETURN_IF_ERROR(CheckRange("train.lr_decay_start", t.lr_decay_start, 0, 1));
  NV_RETURN_IF_ERROR(CheckRange("train.lr_final_factor", t.lr_final_factor, 0, 1, true));
  NV_RETURN_IF_ERROR(CheckRange("train.adam_beta1", t.adam_beta1, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("train.adam_beta2", t.adam_beta2, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("train.adam_eps", t.adam_eps, 0, 1, true));
  NV_RETURN_IF_ERROR(CheckRange("train.weight_decay", t.weight_decay, 0, 1));
  NV_RETURN_IF_ERROR(CheckRange("train.huber_delta", t.huber_delta, 0, 10, true));
  NV_RETURN_IF_ERROR(CheckRange("train.distortion_weight", t.distortion_weight, 0, 10));
  NV_RETURN_IF_ERROR(CheckRange("train.min_transmittance", t.min_transmittance, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("train.coarse_step_factor", t.coarse_step_factor, 1, 16));
  NV_RETURN_IF_ERROR(CheckRange("train.coarse_step_fraction", t.coarse_step_fraction, 0, 1));
  NV_RETURN_IF_ERROR(CheckRange("train.holdout_every", t.holdout_every, 0, 1e9));
  if (t.holdout_every == 1)
    return InvalidArgumentError(
        "train.holdout_every must be 0 (no held-out frames) or >= 2, got 1");
  NV_RETURN_IF_ERROR(CheckRange("train.eval_max_frames", t.eval_max_frames, 0, 1e9));

  const RenderOptions& r = render;
  if (r.background.size() != 3)
    return InvalidArgumentError("render.background must be a list of 3 numbers in [0, 1], got " +
                                std::to_string(r.background.size()) + " numbers");
  for (int i = 0; i < 3; ++i)
    NV_RETURN_IF_ERROR(
        CheckRange("render.background[" + std::to_string(i) + "]", r.background[i], 0, 1));
  NV_RETURN_IF_ERROR(
      CheckRange("render.min_transmittance", r.min_transmittance, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("render.min_color_weight", r.min_color_weight, 0, 1, false, true));
  if (r.depth_mode != "expected" && r.depth_mode != "median")
    return InvalidArgumentError("render.depth_mode must be 'expected' or 'median', got '" +
                                r.depth_mode + "'");
  NV_RETURN_IF_ERROR(CheckRange("render.min_depth_opacity", r.min_depth_opacity, 0, 1));
  NV_RETURN_IF_ERROR(CheckRange("render.step_scale", r.step_scale, 1, 8));
  NV_RETURN_IF_ERROR(
      CheckRange("render.occupancy_threshold", r.occupancy_threshold, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("render.tile_rays", r.tile_rays, 16, 65536));
  NV_RETURN_IF_ERROR(CheckRange("render.max_rounds_samples", r.max_rounds_samples, 1, 256));
  if (r.mode != "exact" && r.mode != "baked")
    return InvalidArgumentError("render.mode must be 'exact' or 'baked', got '" + r.mode + "'");
  NV_RETURN_IF_ERROR(CheckRange("render.bake_subdivision", r.bake_subdivision, 1, 8));
  NV_RETURN_IF_ERROR(CheckRange("render.bake_min_alpha", r.bake_min_alpha, 0, 1, false, true));
  NV_RETURN_IF_ERROR(CheckRange("render.bake_max_mb", r.bake_max_mb, 1, 65536));
  return Status::Ok();
}

Result<NerfOptions> PresetOptions(const std::string& preset) {
  // The struct defaults are the "default" preset: <= 15 minutes on 2 cores
  // (12 minutes of training, then the held-out evaluation and saving).
  // Measured on the simulated ar_table_01 (README, Measured): at equal
  // iterations 2^18-row tables gave +1.6 dB held-out PSNR over 2^15 (hash
  // collisions blur this texture-rich scene), and 2^15-sample batches give
  // twice the optimizer steps of 2^16 in the same time.
  NerfOptions o;
  o.preset = preset;
  if (preset == "demo") {
    // <= 4 minutes on 2 cores: a 190 s cap and 10 held-out frames evaluated.
    o.model.grid.max_resolution = 512;
    o.train.iterations = 2000;
    o.train.max_seconds = 190;
    o.train.eval_max_frames = 10;
  } else if (preset == "default") {
  } else if (preset == "quality") {
    // Larger tables, a deeper colour network and no time cap.
    o.model.grid.log2_table_size = 19;
    o.model.grid.max_resolution = 2048;
    o.model.color_hidden_layers = 2;
    o.march.steps_per_diagonal = 1024;
    o.train.iterations = 20000;
    o.train.batch_samples = 1 << 17;
    o.train.max_seconds = 0;
  } else {
    return InvalidArgumentError("preset must be one of demo, default, quality, got '" + preset +
                                "'");
  }
  return o;
}

Result<NerfOptions> ParseNerfOptions(const std::string& yaml, const NerfOptions& base,
                                     const std::string& origin) {
  NerfOptions o = base;
  if (yaml.find_first_not_of(" \t\r\n") == std::string::npos) {
    NV_RETURN_IF_ERROR(o.Validate());
    return o;
  }
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(yaml, origin));
  YamlReader r(root, "");
  if (r.Has("preset")) {
    std::string preset;
    NV_RETURN_IF_ERROR(r.Get("preset", &preset));
    auto p = PresetOptions(preset);
    if (!p.ok()) return p.status();
    o = *p;
    o.threads = base.threads;
  }
  NV_RETURN_IF_ERROR(r.Get("threads", &o.threads));
  YamlReader sub;
  NV_RETURN_IF_ERROR(r.Child("model", &sub));
  NV_RETURN_IF_ERROR(ReadModel(sub, &o.model));
  NV_RETURN_IF_ERROR(r.Child("scene", &sub));
  NV_RETURN_IF_ERROR(ReadScene(sub, &o.scene));
  NV_RETURN_IF_ERROR(r.Child("occupancy", &sub));
  NV_RETURN_IF_ERROR(ReadOccupancy(sub, &o.occupancy));
  NV_RETURN_IF_ERROR(r.Child("march", &sub));
  NV_RETURN_IF_ERROR(ReadMarch(sub, &o.march));
  NV_RETURN_IF_ERROR(r.Child("train", &sub));
  NV_RETURN_IF_ERROR(ReadTrain(sub, &o.train));
  NV_RETURN_IF_ERROR(r.Child("render", &sub));
  NV_RETURN_IF_ERROR(ReadRender(sub, &o.render));
  NV_RETURN_IF_ERROR(r.Finish());
  NV_RETURN_IF_ERROR(o.Validate());
  return o;
}

std::string ModelOptionsToYaml(const ModelOptions& model, const MarchOptions& march) {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "model" << YAML::Value << YAML::BeginMap;
  EmitGrid(e, model);
  e << YAML::Key << "hidden_width" << YAML::Value << model.hidden_width;
  e << YAML::Key << "geo_features" << YAML::Value << model.geo_features;
  e << YAML::Key << "color_hidden_layers" << YAML::Value << model.color_hidden_layers;
  e << YAML::Key << "density_logit_max" << YAML::Value << model.density_logit_max;
  e << YAML::EndMap;
  e << YAML::Key << "march" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "steps_per_diagonal" << YAML::Value << march.steps_per_diagonal;
  e << YAML::Key << "cone_angle" << YAML::Value << march.cone_angle;
  e << YAML::Key << "max_samples_per_ray" << YAML::Value << march.max_samples_per_ray;
  e << YAML::EndMap;
  e << YAML::EndMap;
  return e.c_str();
}

Status ParseModelOptionsYaml(const std::string& yaml, ModelOptions* model, MarchOptions* march) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseString(yaml, "model header"));
  YamlReader r(root, "");
  YamlReader sub;
  *model = ModelOptions();
  *march = MarchOptions();
  NV_RETURN_IF_ERROR(r.Child("model", &sub));
  NV_RETURN_IF_ERROR(ReadModel(sub, model));
  NV_RETURN_IF_ERROR(r.Child("march", &sub));
  NV_RETURN_IF_ERROR(ReadMarch(sub, march));
  NV_RETURN_IF_ERROR(r.Finish());
  NV_RETURN_IF_ERROR(ValidateModel(*model, "model"));
  NV_RETURN_IF_ERROR(ValidateMarch(*march, "march"));
  return Status::Ok();
}

}  // namespace nerfvins::nerf
