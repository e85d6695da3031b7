// What `nerfvins-map` does, as library calls (the main only parses the
// command line): build a map folder from a mapping dataset with a renderer
// plugin, render a map at a pose, and report on a map.
//
// build (RunMapBuild):
//   1. find the renderer plugin (NOT_FOUND lists the available renderers);
//   2. read the ASL dataset (server/sensor/io.h) and the Kalibr calibration
//      (default <dataset>/kalibr_imucam_chain.yaml);
//   3. keyframe poses: the IMU trajectory (ground truth, or a TUM / ASL pose
//      file such as a VIO run's output) interpolated at t_cam + time_offset,
//      T_world_cam = T_world_imu * T_imu_cam (keyframe_selection.h);
//   4. keyframe selection by translation / rotation thresholds adapted to a
//      target count;
//   5. writes <out>/images/NNNNNN.png (RGB, resized to the map resolution),
//      <out>/transforms.json (transforms_json.h; camera-to-map, OpenGL axes,
//      the scaled camera, timestamps, scene bounds = camera centres grown by
//      bounds_margin) and <out>/map.yaml (map_yaml.h);
//   6. the renderer's build_map through the plugin host (progress on the log
//      stream), its metrics merged into map.yaml and the model checksummed.
// The map frame is the world frame of the poses (scale 1).
//
// render (RunMapRender): the map's renderer (or another one) loads the map
// and renders T_map_cam with the map's keyframe camera (optionally resized);
// writes the RGB PNG and, if asked, the depth as a 16-bit PNG in millimetres
// (0 = unknown; renderers without depth are an error then).
//
// info (RunMapInfo): map.yaml essentials, keyframe count, bounds, build
// metrics and whether model_sha256 matches the model file (DATA_LOSS when not).
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/interfaces/renderer.h"

namespace nerfvins::map {

struct MapBuildOptions {
  std::string dataset_dir;        ///< ASL dataset (folder with mav0/). Required.
  std::string renderer;           ///< renderer plugin short name or .so path. Required.
  std::string out_dir;            ///< the map folder to write (created). Required.
  std::string config_path;        ///< renderer YAML file for build_map ("" = none)
  std::string calib_path;         ///< Kalibr camchain; "" = <dataset>/kalibr_imucam_chain.yaml
  std::string cam_name = "cam0";  ///< camera of the camchain
  /// "gt" (mav0/state_groundtruth_estimate0) or a pose file (TUM, or an ASL
  /// ground-truth CSV) of IMU poses in the world.
  std::string poses = "gt";
  int target_count = 300;                ///< keyframes wanted, >= 1
  double min_translation_m = 0.0;        ///< minimum keyframe spacing, m; 0 = automatic
  double min_rotation_deg = 0.0;         ///< minimum keyframe rotation, deg; 0 = automatic
  int width = 0, height = 0;             ///< map image size; 0 = the dataset's
  double scale = 0.0;                    ///< or a scale of the dataset camera, (0, 8]; 0 = 1
  double bounds_margin_m = 1.5;          ///< scene bounds = camera centres +- this, >= 0
  double max_pose_gap_s = 0.25;          ///< no pose across trajectory gaps longer than this
  std::string name;                      ///< map id; "" = the out folder's name
  std::vector<std::string> plugin_dirs;  ///< searched before the default plugin path
  bool force = false;                    ///< replace an existing map in out_dir
  bool progress = true;                  ///< progress lines on the log stream

  Status Validate() const;
};

struct MapBuildSummary {
  std::string map_dir;
  std::string renderer_name, renderer_version;
  int dataset_frames = 0;    ///< cam0 frames in the dataset
  int frames_with_pose = 0;  ///< of which had a pose
  int keyframes = 0;
  double translation_threshold_m = 0.0, rotation_threshold_deg = 0.0;
  Camera camera;  ///< the map's keyframe camera
  Vec3 bounds_min = Vec3::Zero(), bounds_max = Vec3::Zero();
  std::string model_file, model_sha256;
  std::string metrics_yaml;  ///< as the renderer returned it
  double seconds_total = 0.0, seconds_build_map = 0.0;

  std::string BriefReport() const;
};

/// Builds a map folder (see the file comment). `out` gets the summary,
/// `log` the progress lines.
Result<MapBuildSummary> RunMapBuild(const MapBuildOptions& options, std::ostream& out,
                                    std::ostream& log);

struct MapRenderOptions {
  std::string map_dir;         ///< Required.
  SE3d T_map_cam;              ///< the pose to render (OpenCV camera axes)
  std::string out_path;        ///< RGB PNG. Required.
  std::string depth_out_path;  ///< 16-bit PNG in mm; "" = none
  int width = 0, height = 0;   ///< 0 = the keyframe camera's (one given: keep aspect)
  std::string renderer;        ///< "" = map.yaml's
  std::string config_path;     ///< renderer YAML for create ("" = none)
  std::vector<std::string> plugin_dirs;

  Status Validate() const;
};

/// Renders a map at a pose and writes the image(s). Prints the rendered pose
/// (T_map_rendered; the keyframe renderer returns its keyframe's) and camera.
Result<RenderedView> RunMapRender(const MapRenderOptions& options, std::ostream& out);

struct MapInfoReport {
  std::string name, renderer_name, renderer_version;
  int keyframes_yaml = 0;        ///< map.yaml keyframes.count
  int keyframes_transforms = 0;  ///< frames in transforms.json
  bool has_model = false;
  bool checksum_ok = false;  ///< model_sha256 matches (false if no model)
  std::string checksum_actual;
};

/// Prints the report to `out`. DATA_LOSS (after printing) when the model's
/// checksum does not match or the model file is missing.
Result<MapInfoReport> RunMapInfo(const std::string& map_dir, std::ostream& out);

/// "x y z qx qy qz qw" (spaces and/or commas) -> T_map_cam; the quaternion
/// must have norm within 1e-3 of 1 (it is normalized).
Result<SE3d> ParsePose(const std::string& text);
/// "WxH" -> (W, H), both in [1, 16384].
Result<std::pair<int, int>> ParseResolution(const std::string& text);

/// The renderer's camera for a size request: `camera` itself when both are
/// 0, Resized(width, height), and with one of them 0 the other from the
/// aspect ratio.
Result<Camera> CameraForSize(const Camera& camera, int width, int height);

}  // namespace nerfvins::map
