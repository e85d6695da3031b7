// nerfvins-nerf: synthetic scenes, LLFF conversion, training and rendering of
// the hash-grid radiance field (plugin "nerf"). See plugins/renderer_nerf/README.md.
#include <CLI/CLI.hpp>
#include <cstdio>

#include "plugins/renderer_nerf/nerf_tool.h"

int main(int argc, char** argv) {
  using namespace nerfvins::nerf;
  CLI::App app{"nerfvins-nerf: train and render the hash-grid radiance field on the CPU"};
  app.require_subcommand(1);

  SynthToolOptions synth;
  auto* s =
      app.add_subcommand("synth", "write a synthetic map folder (textured room, table, objects)");
  s->add_option("--out", synth.out_dir, "map folder to write")->required();
  s->add_option("--width", synth.scene.width, "image width")->capture_default_str();
  s->add_option("--height", synth.scene.height, "image height")->capture_default_str();
  s->add_option("--frames", synth.scene.frames, "keyframes on the orbit")->capture_default_str();
  s->add_option("--hfov", synth.scene.hfov_deg, "horizontal field of view, degrees")
      ->capture_default_str();
  s->add_flag("!--no-distortion", synth.scene.distortion,
              "pinhole images instead of radtan-distorted ones");

  LlffToolOptions llff;
  auto* l = app.add_subcommand(
      "llff", "convert an LLFF capture (poses_bounds.npy + images) into a map folder");
  l->add_option("--in", llff.input_dir, "LLFF folder")->required();
  l->add_option("--images", llff.image_subdir, "image sub-folder")->capture_default_str();
  l->add_option("--out", llff.out_dir, "map folder to write")->required();

  TrainToolOptions train;
  auto* t = app.add_subcommand("train", "train model.nvnerf for a map folder (build_map)");
  t->add_option("--map", train.map_dir, "map folder with transforms.json")->required();
  t->add_option("--config", train.config_file, "YAML options (see README)");
  t->add_option("--set", train.overrides,
                "override, e.g. --set train.iterations=2000 (repeatable)");
  t->add_option("--metrics-out", train.metrics_out, "write the metrics YAML to this file");

  RenderToolOptions render;
  auto* r =
      app.add_subcommand("render", "render keyframes of a trained map, report PSNR and timing");
  r->add_option("--map", render.map_dir, "map folder with model.nvnerf")->required();
  r->add_option("--config", render.config_file, "YAML options");
  r->add_option("--set", render.overrides, "override, e.g. --set render.min_transmittance=0.05");
  r->add_option("--out", render.out_dir, "write render_*.png / depth_*.png here");
  r->add_option("--repeat", render.repeat, "renders per frame (the first is a warm-up)")
      ->capture_default_str();
  r->add_option("--max-frames", render.max_frames, "frames to render")->capture_default_str();
  r->add_option("--scale", render.scale, "render at this fraction of the keyframe size")
      ->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  nerfvins::Status st;
  if (*s)
    st = RunSynth(synth);
  else if (*l)
    st = RunLlffConvert(llff);
  else if (*t)
    st = RunTrain(train);
  else
    st = RunRender(render);
  if (!st.ok()) {
    std::fprintf(stderr, "nerfvins-nerf: error: %s\n", st.ToString().c_str());
    return 1;
  }
  return 0;
}
