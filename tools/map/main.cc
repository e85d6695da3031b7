// nerfvins-map: build a prior map from a mapping dataset with a renderer
// plugin, render a map at a pose, and report on a map. A thin wrapper around
// tools/map/run_map.h.
#include <CLI/CLI.hpp>
#include <iostream>

#include "tools/map/run_map.h"

namespace {

int Fail(const std::string& what, const nerfvins::Status& s) {
  std::cout.flush();
  std::cerr << "nerfvins-map " << what << ": error: " << s.message() << " ["
            << nerfvins::StatusCodeName(s.code()) << "]\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace nerfvins;
  CLI::App app(
      "Prior maps for NeRF-VINS: a folder with map.yaml, transforms.json (keyframes, "
      "instant-ngp convention) and the renderer's model (docs/MAP_FORMAT.md).",
      "nerfvins-map");
  app.require_subcommand(1);

  // ---- build ----
  map::MapBuildOptions b;
  std::string resolution;
  bool quiet = false;
  CLI::App* build = app.add_subcommand(
      "build",
      "Select keyframes of an ASL dataset (poses from ground truth or a TUM file), write the map "
      "folder and train / prepare the renderer's model (its build_map).");
  build->add_option("--dataset", b.dataset_dir, "ASL/EuRoC dataset folder (holding mav0/)")
      ->required();
  build
      ->add_option("--renderer", b.renderer,
                   "renderer plugin: keyframe, mesh, nerf, ... (or a .so path)")
      ->required();
  build->add_option("--out", b.out_dir, "map folder to write")->required();
  build->add_option("--config", b.config_path, "renderer options (YAML file) for build_map");
  build->add_option("--calib", b.calib_path,
                    "Kalibr camchain YAML (default: DATASET/kalibr_imucam_chain.yaml)");
  build->add_option("--cam", b.cam_name, "camera of the camchain")->capture_default_str();
  build
      ->add_option(
          "--poses", b.poses,
          "keyframe poses: gt (the dataset's ground truth) or a TUM / ASL file of IMU poses "
          "(e.g. a VIO run's output)")
      ->capture_default_str();
  build->add_option("--target-count", b.target_count, "keyframes wanted (thresholds adapt to it)")
      ->capture_default_str();
  build->add_option("--min-translation", b.min_translation_m,
                    "minimum distance between keyframes, metres (0 = automatic)");
  build->add_option("--min-rotation", b.min_rotation_deg,
                    "minimum rotation between keyframes, degrees (0 = automatic)");
  auto* res =
      build->add_option("--resolution", resolution, "map image size WxH (default: the dataset's)");
  build->add_option("--scale", b.scale, "map image size as a scale of the dataset camera")
      ->excludes(res);
  build
      ->add_option("--bounds-margin", b.bounds_margin_m,
                   "scene bounds = keyframe camera centres +- this, metres")
      ->capture_default_str();
  build
      ->add_option("--max-pose-gap", b.max_pose_gap_s,
                   "frames in pose gaps longer than this (seconds) get no pose")
      ->capture_default_str();
  build->add_option("--name", b.name, "map id (default: the --out folder name)");
  build->add_option("--plugin-path", b.plugin_dirs,
                    "extra plugin folders, searched first (repeatable, or colon-separated)");
  build->add_flag("--force", b.force, "replace a map already in --out");
  build->add_flag("--quiet", quiet, "no progress lines on stderr");

  // ---- render ----
  map::MapRenderOptions r;
  std::string pose_text;
  CLI::App* render = app.add_subcommand("render", "Render a map at a pose (T_map_cam) to a PNG.");
  render->add_option("--map", r.map_dir, "map folder")->required();
  render
      ->add_option("--pose", pose_text,
                   "\"x y z qx qy qz qw\": the camera pose in the map (OpenCV camera axes)")
      ->required();
  render->add_option("--out", r.out_path, "output RGB PNG")->required();
  render->add_option("--depth-out", r.depth_out_path,
                     "output depth PNG (uint16, millimetres, 0 = unknown)");
  render->add_option("--width", r.width, "image width (default: the keyframe camera's)");
  render->add_option("--height", r.height, "image height (default: the keyframe camera's)");
  render->add_option("--renderer", r.renderer, "renderer plugin (default: the map's)");
  render->add_option("--config", r.config_path, "renderer options (YAML file)");
  render->add_option("--plugin-path", r.plugin_dirs, "extra plugin folders, searched first");

  // ---- info ----
  std::string info_map;
  CLI::App* info = app.add_subcommand(
      "info",
      "Print a map's essentials, keyframes, bounds, build metrics and model checksum check.");
  info->add_option("--map", info_map, "map folder")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 1;
  }

  if (*build) {
    if (!resolution.empty()) {
      Result<std::pair<int, int>> wh = map::ParseResolution(resolution);
      if (!wh.ok()) return Fail("build", wh.status());
      b.width = wh->first;
      b.height = wh->second;
    }
    b.progress = !quiet;
    Result<map::MapBuildSummary> s = map::RunMapBuild(b, std::cout, std::cerr);
    if (!s.ok()) return Fail("build", s.status());
    return 0;
  }
  if (*render) {
    Result<SE3d> pose = map::ParsePose(pose_text);
    if (!pose.ok()) return Fail("render", pose.status());
    r.T_map_cam = *pose;
    Result<RenderedView> v = map::RunMapRender(r, std::cout);
    if (!v.ok()) return Fail("render", v.status());
    return 0;
  }
  if (*info) {
    Result<map::MapInfoReport> rep = map::RunMapInfo(info_map, std::cout);
    if (!rep.ok()) return Fail("info", rep.status());
    return 0;
  }
  return 1;
}
