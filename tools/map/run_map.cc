#include "tools/map/run_map.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "nerfvins/sdk/map_folder.h"
#include "nerfvins/sdk/map_images.h"
#include "server/plugin_host/plugin_host.h"
#include "server/sensor/io.h"
#include "tools/map/keyframe_selection.h"

namespace nerfvins::map {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string Fmt(double v, int precision = 3) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(precision) << v;
  return os.str();
}

std::string Vec3Text(const Vec3& v, int precision = 3) {
  return "[" + Fmt(v.x(), precision) + ", " + Fmt(v.y(), precision) + ", " + Fmt(v.z(), precision) +
         "]";
}

std::string CameraText(const Camera& c) {
  std::ostringstream os;
  os << c.width() << "x" << c.height() << " " << DistortionModelName(c.model()) << " fx "
     << Fmt(c.fx()) << " fy " << Fmt(c.fy()) << " cx " << Fmt(c.cx()) << " cy " << Fmt(c.cy());
  if (c.model() != DistortionModel::kNone) {
    const Vec4 d = c.distortion();
    os << " d [" << d[0] << ", " << d[1] << ", " << d[2] << ", " << d[3] << "]";
  }
  return os.str();
}

/// A YAML scalar with 9 significant digits (informative numbers such as
/// thresholds and timings; yaml-cpp would otherwise print 17).
YAML::Node Short(double v) {
  std::ostringstream os;
  os << std::setprecision(9) << v;
  return YAML::Node(os.str());
}

std::string PoseText(const SE3d& T) {
  std::ostringstream os;
  os << std::setprecision(9) << T.p().x() << " " << T.p().y() << " " << T.p().z() << " "
     << T.q().x() << " " << T.q().y() << " " << T.q().z() << " " << T.q().w();
  return os.str();
}

/// Progress lines "[nerfvins-map] <what>: 42% <message>", at most every 0.5 s
/// (the first, the last and a changed stage always print).
class ProgressPrinter {
 public:
  ProgressPrinter(std::ostream& log, bool enabled) : log_(log), enabled_(enabled) {}
  void Stage(const std::string& what) {
    if (enabled_) log_ << "[nerfvins-map] " << what << std::endl;
  }
  void Report(const std::string& what, double fraction, const std::string& message) {
    if (!enabled_) return;
    const auto now = Clock::now();
    const bool changed = what != what_;
    if (!changed && fraction < 1.0 && now - last_ < std::chrono::milliseconds(500)) return;
    what_ = what;
    last_ = now;
    log_ << "[nerfvins-map] " << what << ": " << std::setw(3)
         << static_cast<int>(std::lround(100.0 * std::clamp(fraction, 0.0, 1.0))) << "%"
         << (message.empty() ? "" : " " + message) << std::endl;
  }

 private:
  std::ostream& log_;
  bool enabled_;
  std::string what_;
  Clock::time_point last_{};
};

PluginHost MakeHost(const std::vector<std::string>& plugin_dirs) {
  PluginHostOptions o;
  for (const std::string& d : plugin_dirs) {
    // Accept colon-separated lists too ($PATH style).
    std::stringstream ss(d);
    std::string part;
    while (std::getline(ss, part, ':'))
      if (!part.empty()) o.search_dirs.push_back(part);
  }
  return PluginHost(o);
}

/// Loads the renderer; NOT_FOUND lists the renderers that are available.
Result<std::shared_ptr<const PluginLibrary>> LoadRenderer(const PluginHost& host,
                                                          const std::string& name) {
  Result<std::shared_ptr<const PluginLibrary>> lib = host.Load(PluginKind::kRenderer, name);
  if (lib.ok() || lib.status().code() != StatusCode::kNotFound) return lib;
  const PluginListing listing = host.ListPlugins();
  std::string available;
  for (const PluginInfo& p : listing.plugins)
    if (p.kind == PluginKind::kRenderer) available += (available.empty() ? "" : ", ") + p.name;
  std::string dirs;
  for (const std::string& d : listing.searched_dirs) dirs += (dirs.empty() ? "" : ":") + d;
  return NotFoundError(
      "unknown renderer '" + name + "': no " + PluginFileName(PluginKind::kRenderer, name) +
      " on the plugin path (" + dirs + "); available renderers: " +
      (available.empty() ? std::string("none") : available) + " (add a folder with --plugin-path)");
}

Result<std::string> ReadTextFile(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) return NotFoundError(what + " '" + path + "' not found");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// The 8-bit BGR image of a dataset frame (grey, colour, 16-bit, alpha).
Result<cv::Mat> ReadFrameBgr(const std::string& path) {
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot decode '" + path + "': " + e.what());
  }
  if (img.empty()) return DataLossError("cannot decode '" + path + "'");
  if (img.depth() == CV_16U) img.convertTo(img, CV_8U, 1.0 / 256.0);
  if (img.depth() != CV_8U)
    return DataLossError("'" + path + "' has an unsupported pixel depth (8 or 16 bit expected)");
  cv::Mat bgr;
  if (img.channels() == 1)
    cv::cvtColor(img, bgr, cv::COLOR_GRAY2BGR);
  else if (img.channels() == 4)
    cv::cvtColor(img, bgr, cv::COLOR_BGRA2BGR);
  else if (img.channels() == 3)
    bgr = img;
  else
    return DataLossError("'" + path + "' has " + std::to_string(img.channels()) + " channels");
  return bgr;
}

Status CheckOutDir(const std::string& out_dir, bool force) {
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec))
    return InvalidArgumentError("--out '" + out_dir + "' exists and is not a folder");
  const bool has_map = fs::exists(fs::path(out_dir) / "map.yaml", ec) ||
                       fs::exists(fs::path(out_dir) / "transforms.json", ec) ||
                       fs::exists(fs::path(out_dir) / "images", ec);
  if (has_map && !force)
    return FailedPreconditionError("--out '" + out_dir +
                                   "' already holds a map (map.yaml / transforms.json / images/); "
                                   "pass --force to replace it");
  if (has_map) {
    fs::remove(fs::path(out_dir) / "map.yaml", ec);
    fs::remove(fs::path(out_dir) / "transforms.json", ec);
    fs::remove_all(fs::path(out_dir) / "images", ec);
    if (ec) return InternalError("cannot clear the old map in '" + out_dir + "': " + ec.message());
  }
  fs::create_directories(fs::path(out_dir) / "images", ec);
  if (ec) return InternalError("cannot create '" + out_dir + "/images': " + ec.message());
  return Status::Ok();
}

}  // namespace

// ---------------------------------------------------------------------------
// Parsing helpers
// ---------------------------------------------------------------------------

Result<SE3d> ParsePose(const std::string& text) {
  std::string t = text;
  std::replace(t.begin(), t.end(), ',', ' ');
  std::istringstream is(t);
  std::vector<double> v;
  std::string tok;
  while (is >> tok) {
    char* end = nullptr;
    const double x = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(x))
      return InvalidArgumentError("--pose: '" + tok + "' is not a finite number");
    v.push_back(x);
  }
  if (v.size() != 7)
    return InvalidArgumentError("--pose needs 7 numbers \"x y z qx qy qz qw\" (T_map_cam), got " +
                                std::to_string(v.size()));
  const double n = std::sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]);
  if (std::abs(n - 1.0) > 1e-3)
    return InvalidArgumentError("--pose: the quaternion (qx qy qz qw) must have unit norm, got " +
                                Fmt(n, 6));
  return SE3d(QuatFromXYZW(v[3], v[4], v[5], v[6]), Vec3(v[0], v[1], v[2]));
}

Result<std::pair<int, int>> ParseResolution(const std::string& text) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X'))
    return InvalidArgumentError("--resolution must be WxH (e.g. 424x240), got '" + text + "'");
  if (w < 1 || h < 1 || w > 16384 || h > 16384)
    return InvalidArgumentError("--resolution: W and H must be in [1, 16384], got '" + text + "'");
  return std::make_pair(w, h);
}

Result<Camera> CameraForSize(const Camera& c, int width, int height) {
  if (width < 0 || height < 0 || width > 16384 || height > 16384)
    return InvalidArgumentError("--width / --height must be in [1, 16384]");
  if (width == 0 && height == 0) return c;
  if (width == 0)
    width = std::max(
        1, static_cast<int>(std::lround(static_cast<double>(height) * c.width() / c.height())));
  if (height == 0)
    height = std::max(
        1, static_cast<int>(std::lround(static_cast<double>(width) * c.height() / c.width())));
  return c.Resized(width, height);
}

// ---------------------------------------------------------------------------
// build
// ---------------------------------------------------------------------------

Status MapBuildOptions::Validate() const {
  if (dataset_dir.empty()) return InvalidArgumentError("--dataset is required");
  if (renderer.empty()) return InvalidArgumentError("--renderer is required");
  if (out_dir.empty()) return InvalidArgumentError("--out is required");
  if (target_count < 1)
    return InvalidArgumentError("--target-count must be >= 1, got " + std::to_string(target_count));
  if (!(min_translation_m >= 0.0) || !std::isfinite(min_translation_m))
    return InvalidArgumentError("--min-translation must be >= 0 metres, got " +
                                Fmt(min_translation_m));
  if (!(min_rotation_deg >= 0.0 && min_rotation_deg <= 180.0))
    return InvalidArgumentError("--min-rotation must be in [0, 180] degrees, got " +
                                Fmt(min_rotation_deg));
  if ((width > 0 || height > 0) && scale > 0.0)
    return InvalidArgumentError("give --resolution or --scale, not both");
  if (width < 0 || height < 0 || (width > 0) != (height > 0))
    return InvalidArgumentError("--resolution needs both W and H > 0");
  if (!(scale >= 0.0 && scale <= 8.0))
    return InvalidArgumentError("--scale must be in (0, 8], got " + Fmt(scale));
  if (!(bounds_margin_m >= 0.0) || !std::isfinite(bounds_margin_m))
    return InvalidArgumentError("--bounds-margin must be >= 0 metres, got " + Fmt(bounds_margin_m));
  if (!(max_pose_gap_s > 0.0) || !std::isfinite(max_pose_gap_s))
    return InvalidArgumentError("--max-pose-gap must be > 0 seconds, got " + Fmt(max_pose_gap_s));
  if (cam_name.empty()) return InvalidArgumentError("--cam must name a camera (e.g. cam0)");
  return Status::Ok();
}

std::string MapBuildSummary::BriefReport() const {
  std::ostringstream os;
  os << "map:        " << map_dir << "\n"
     << "renderer:   " << renderer_name << " " << renderer_version << "\n"
     << "frames:     " << dataset_frames << " in the dataset, " << frames_with_pose
     << " with a pose\n"
     << "keyframes:  " << keyframes << " (thresholds " << Fmt(translation_threshold_m) << " m / "
     << Fmt(rotation_threshold_deg, 2) << " deg)\n"
     << "camera:     " << CameraText(camera) << "\n"
     << "bounds:     " << Vec3Text(bounds_min) << " .. " << Vec3Text(bounds_max) << " m\n"
     << "model:      "
     << (model_file.empty() ? std::string("(none)") : model_file + " sha256 " + model_sha256)
     << "\n"
     << "time:       " << Fmt(seconds_total, 2) << " s (build_map " << Fmt(seconds_build_map, 2)
     << " s)\n";
  return os.str();
}

Result<MapBuildSummary> RunMapBuild(const MapBuildOptions& o, std::ostream& out,
                                    std::ostream& log) {
  const auto t_start = Clock::now();
  NV_RETURN_IF_ERROR(o.Validate());
  ProgressPrinter progress(log, o.progress);
  std::error_code ec;
  if (!fs::is_directory(o.dataset_dir, ec))
    return NotFoundError("--dataset '" + o.dataset_dir + "' is not a folder");

  // 1. The renderer first: a typo should not cost a dataset read.
  const PluginHost host = MakeHost(o.plugin_dirs);
  NV_ASSIGN_OR_RETURN(std::shared_ptr<const PluginLibrary> renderer,
                      LoadRenderer(host, o.renderer));
  std::string config_yaml;
  if (!o.config_path.empty()) {
    NV_ASSIGN_OR_RETURN(config_yaml, ReadTextFile(o.config_path, "--config"));
  }

  // 2. Dataset + calibration.
  progress.Stage("reading dataset " + o.dataset_dir);
  AslReadOptions read;
  read.read_groundtruth = o.poses == "gt";
  NV_ASSIGN_OR_RETURN(AslDataset data, ReadAslDataset(o.dataset_dir, read));
  if (data.cam0.empty())
    return FailedPreconditionError("dataset '" + o.dataset_dir + "' has no cam0 frames");
  const std::string calib_path =
      o.calib_path.empty() ? (fs::path(o.dataset_dir) / "kalibr_imucam_chain.yaml").string()
                           : o.calib_path;
  if (!fs::is_regular_file(calib_path, ec))
    return NotFoundError(
        "calibration '" + calib_path + "' not found" +
        (o.calib_path.empty() ? " (pass --calib with the Kalibr camchain YAML)" : ""));
  NV_ASSIGN_OR_RETURN(CameraCalibration calib, ReadKalibrCamchain(calib_path, o.cam_name));

  // 3. Poses of the frames.
  std::vector<StampedSe3> trajectory;
  std::string source;
  if (o.poses == "gt") {
    if (data.groundtruth.empty())
      return FailedPreconditionError(
          "dataset '" + o.dataset_dir +
          "' has no ground truth (mav0/state_groundtruth_estimate0/data.csv); pass --poses FILE");
    for (const GroundTruthState& g : data.groundtruth)
      trajectory.push_back({g.t_ns, g.T_world_imu});
    source = "gt";
  } else {
    NV_ASSIGN_OR_RETURN(std::vector<StampedPose> poses, ReadTrajectoryAnyFormat(o.poses));
    for (const StampedPose& p : poses) trajectory.push_back({SecToNs(p.t_s), p.T_world_body});
    source = fs::absolute(o.poses, ec).lexically_normal().string();
  }
  trajectory = SortedUnique(std::move(trajectory));
  const int64_t offset_ns = SecToNs(calib.time_offset_s);
  const int64_t max_gap_ns = SecToNs(o.max_pose_gap_s);
  std::vector<int> frame_of_pose;
  std::vector<SE3d> T_world_cam;
  for (size_t i = 0; i < data.cam0.size(); ++i) {
    const std::optional<SE3d> T_world_imu =
        InterpolatePose(trajectory, data.cam0[i].t_ns + offset_ns, max_gap_ns);
    if (!T_world_imu) continue;
    frame_of_pose.push_back(static_cast<int>(i));
    T_world_cam.push_back(*T_world_imu * calib.T_imu_cam);
  }
  if (T_world_cam.empty())
    return FailedPreconditionError("no cam0 frame has a pose: the pose source (" + source +
                                   ") covers none of the " + std::to_string(data.cam0.size()) +
                                   " frame times (t_cam + time_offset " +
                                   Fmt(calib.time_offset_s, 6) + " s)");

  // 4. Keyframes.
  KeyframeSelectionOptions sel_opts;
  sel_opts.target_count = o.target_count;
  sel_opts.min_translation_m = o.min_translation_m;
  sel_opts.min_rotation_deg = o.min_rotation_deg;
  NV_RETURN_IF_ERROR(sel_opts.Validate());
  const KeyframeSelection sel = SelectKeyframes(T_world_cam, sel_opts);
  progress.Stage("selected " + std::to_string(sel.indices.size()) + " keyframes of " +
                 std::to_string(T_world_cam.size()) + " posed frames (thresholds " +
                 Fmt(sel.translation_m) + " m / " + Fmt(sel.rotation_deg, 2) + " deg)");

  // 5. The map camera and the folder.
  Camera camera = calib.camera;
  if (o.width > 0) camera = calib.camera.Resized(o.width, o.height);
  if (o.scale > 0.0) camera = calib.camera.Scaled(o.scale);
  NV_RETURN_IF_ERROR(CheckOutDir(o.out_dir, o.force));
  const std::string map_dir = fs::absolute(o.out_dir, ec).lexically_normal().string();

  TransformsJson transforms;
  transforms.camera = camera;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (size_t k = 0; k < sel.indices.size(); ++k) {
    const int pose_index = sel.indices[k];
    const ImageRecord& rec = data.cam0[frame_of_pose[pose_index]];
    NV_ASSIGN_OR_RETURN(cv::Mat bgr, ReadFrameBgr(rec.path));
    if (bgr.cols != calib.camera.width() || bgr.rows != calib.camera.height())
      return FailedPreconditionError(
          "dataset image '" + rec.path + "' is " + std::to_string(bgr.cols) + "x" +
          std::to_string(bgr.rows) + " but the calibration camera (" + calib_path + ") is " +
          std::to_string(calib.camera.width()) + "x" + std::to_string(calib.camera.height()));
    if (bgr.cols != camera.width() || bgr.rows != camera.height()) {
      cv::Mat resized;
      const bool shrink = camera.width() < bgr.cols || camera.height() < bgr.rows;
      cv::resize(bgr, resized, cv::Size(camera.width(), camera.height()), 0, 0,
                 shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
      bgr = resized;
    }
    const std::string name = KeyframeImageName(static_cast<int>(k));
    NV_RETURN_IF_ERROR(WriteKeyframePng((fs::path(map_dir) / name).string(), bgr));
    MapFrame f;
    f.index = static_cast<int>(k);
    f.file_path = name;
    f.timestamp_ns = rec.t_ns;
    f.T_map_cam = T_world_cam[pose_index];
    lo = lo.cwiseMin(f.T_map_cam.p());
    hi = hi.cwiseMax(f.T_map_cam.p());
    transforms.frames.push_back(f);
    progress.Report("writing keyframe images", static_cast<double>(k + 1) / sel.indices.size(),
                    std::to_string(k + 1) + "/" + std::to_string(sel.indices.size()));
  }
  transforms.bounds =
      SceneBounds{lo - Vec3::Constant(o.bounds_margin_m), hi + Vec3::Constant(o.bounds_margin_m)};
  NV_RETURN_IF_ERROR(
      WriteTransformsJson((fs::path(map_dir) / kTransformsFile).string(), transforms));

  MapYaml yaml;
  yaml.name = o.name.empty() ? fs::path(map_dir).filename().string() : o.name;
  yaml.renderer_name = renderer->info().name;
  yaml.renderer_version = renderer->info().version;
  yaml.keyframe_count = static_cast<int>(transforms.frames.size());
  yaml.keyframe_source = source;
  yaml.keyframe_dataset = fs::absolute(o.dataset_dir, ec).lexically_normal().string();
  YAML::Node selection;
  selection["target_count"] = o.target_count;
  selection["translation_threshold_m"] = Short(sel.translation_m);
  selection["rotation_threshold_deg"] = Short(sel.rotation_deg);
  selection["dataset_frames"] = static_cast<int>(data.cam0.size());
  selection["frames_with_pose"] = static_cast<int>(T_world_cam.size());
  yaml.build["keyframe_selection"] = selection;
  const std::string map_yaml_path = (fs::path(map_dir) / kMapYamlFile).string();
  NV_RETURN_IF_ERROR(WriteMapYaml(map_yaml_path, yaml));

  // 6. The renderer's build_map.
  MapBuildSummary summary;
  const auto t_build = Clock::now();
  if (!renderer->info().has_build_map) {
    progress.Stage("renderer '" + yaml.renderer_name + "' has no build_map: nothing to train");
  } else {
    progress.Stage("build_map (" + yaml.renderer_name + " " + yaml.renderer_version + ")");
    BuildMapRequest req;
    req.map_dir = map_dir;
    req.dataset_dir = yaml.keyframe_dataset;
    req.config_yaml = config_yaml;
    const std::string what = "build_map " + yaml.renderer_name;
    req.progress = [&](double fraction, const std::string& message) {
      progress.Report(what, fraction, message);
      return true;
    };
    Result<std::string> metrics = BuildMap(*renderer, req);
    if (!metrics.ok()) return metrics.status();
    summary.metrics_yaml = *metrics;
    NV_RETURN_IF_ERROR(MergeBuildMetrics(*metrics, map_dir, &yaml)
                           .WithContext("renderer '" + yaml.renderer_name + "'"));
  }
  summary.seconds_build_map = SecondsSince(t_build);
  yaml.build["build_map_seconds"] = Short(std::round(summary.seconds_build_map * 1000.0) / 1000.0);
  NV_RETURN_IF_ERROR(WriteMapYaml(map_yaml_path, yaml));

  summary.map_dir = map_dir;
  summary.renderer_name = yaml.renderer_name;
  summary.renderer_version = yaml.renderer_version;
  summary.dataset_frames = static_cast<int>(data.cam0.size());
  summary.frames_with_pose = static_cast<int>(T_world_cam.size());
  summary.keyframes = static_cast<int>(transforms.frames.size());
  summary.translation_threshold_m = sel.translation_m;
  summary.rotation_threshold_deg = sel.rotation_deg;
  summary.camera = camera;
  summary.bounds_min = transforms.bounds->min;
  summary.bounds_max = transforms.bounds->max;
  summary.model_file = yaml.model_file;
  summary.model_sha256 = yaml.model_sha256;
  summary.seconds_total = SecondsSince(t_start);
  out << summary.BriefReport();
  return summary;
}

// ---------------------------------------------------------------------------
// render
// ---------------------------------------------------------------------------

Status MapRenderOptions::Validate() const {
  if (map_dir.empty()) return InvalidArgumentError("--map is required");
  if (out_path.empty()) return InvalidArgumentError("--out is required");
  if (width < 0 || height < 0 || width > 16384 || height > 16384)
    return InvalidArgumentError("--width / --height must be in [1, 16384]");
  return Status::Ok();
}

Result<RenderedView> RunMapRender(const MapRenderOptions& o, std::ostream& out) {
  NV_RETURN_IF_ERROR(o.Validate());
  const std::string yaml_path = (fs::path(o.map_dir) / kMapYamlFile).string();
  std::error_code ec;
  if (!fs::is_regular_file(yaml_path, ec))
    return NotFoundError("--map '" + o.map_dir +
                         "': no map.yaml (build one with nerfvins-map build)");
  // map.yaml and the model checksum, as every host checks a map before load_map.
  NV_ASSIGN_OR_RETURN(MapYaml yaml, OpenMapFolder(o.map_dir));
  NV_ASSIGN_OR_RETURN(TransformsJson transforms,
                      ReadTransformsJson((fs::path(o.map_dir) / kTransformsFile).string()));
  NV_ASSIGN_OR_RETURN(Camera camera, CameraForSize(transforms.camera, o.width, o.height));
  std::string config_yaml;
  if (!o.config_path.empty()) {
    NV_ASSIGN_OR_RETURN(config_yaml, ReadTextFile(o.config_path, "--config"));
  }
  const PluginHost host = MakeHost(o.plugin_dirs);
  const std::string name = o.renderer.empty() ? yaml.renderer_name : o.renderer;
  NV_ASSIGN_OR_RETURN(std::shared_ptr<const PluginLibrary> lib, LoadRenderer(host, name));
  NV_ASSIGN_OR_RETURN(std::unique_ptr<PluginRenderer> renderer,
                      PluginRenderer::Create(lib, config_yaml));
  NV_RETURN_IF_ERROR(renderer->LoadMap(o.map_dir));
  NV_ASSIGN_OR_RETURN(RenderedView view, renderer->Render(o.T_map_cam, camera));
  if (!o.depth_out_path.empty() && view.depth.empty())
    return FailedPreconditionError("--depth-out: renderer '" + name +
                                   "' returned no depth (the keyframe baseline never does)");
  cv::Mat bgr;
  cv::cvtColor(view.rgb, bgr, cv::COLOR_RGB2BGR);
  try {
    if (!cv::imwrite(o.out_path, bgr)) return InternalError("cannot write '" + o.out_path + "'");
    if (!o.depth_out_path.empty()) {
      cv::Mat mm(view.depth.size(), CV_16UC1);
      for (int y = 0; y < mm.rows; ++y)
        for (int x = 0; x < mm.cols; ++x) {
          const float d = view.depth.at<float>(y, x);
          mm.at<uint16_t>(y, x) =
              (std::isfinite(d) && d > 0.0f)
                  ? static_cast<uint16_t>(std::min(65535.0f, std::round(d * 1000.0f)))
                  : 0;
        }
      if (!cv::imwrite(o.depth_out_path, mm))
        return InternalError("cannot write '" + o.depth_out_path + "'");
    }
  } catch (const cv::Exception& e) {
    return InternalError(std::string("cannot write the output image: ") + e.what());
  }
  out << "renderer:        " << name << " " << lib->info().version << "\n"
      << "asked T_map_cam: " << PoseText(o.T_map_cam) << "\n"
      << "T_map_rendered:  " << PoseText(view.T_map_rendered) << "\n"
      << "camera:          " << CameraText(view.camera) << "\n"
      << "wrote:           " << o.out_path
      << (o.depth_out_path.empty() ? "" : " and " + o.depth_out_path + " (depth, uint16 mm)")
      << "\n";
  return view;
}

// ---------------------------------------------------------------------------
// info
// ---------------------------------------------------------------------------

Result<MapInfoReport> RunMapInfo(const std::string& map_dir, std::ostream& out) {
  if (map_dir.empty()) return InvalidArgumentError("--map is required");
  const std::string yaml_path = (fs::path(map_dir) / kMapYamlFile).string();
  std::error_code ec;
  if (!fs::is_regular_file(yaml_path, ec))
    return NotFoundError("--map '" + map_dir + "': no map.yaml");
  NV_ASSIGN_OR_RETURN(MapYaml yaml, ReadMapYaml(yaml_path));
  NV_ASSIGN_OR_RETURN(TransformsJson transforms,
                      ReadTransformsJson((fs::path(map_dir) / kTransformsFile).string()));
  MapInfoReport r;
  r.name = yaml.name;
  r.renderer_name = yaml.renderer_name;
  r.renderer_version = yaml.renderer_version;
  r.keyframes_yaml = yaml.keyframe_count;
  r.keyframes_transforms = static_cast<int>(transforms.frames.size());
  out << "map:          " << map_dir << "\n"
      << "name:         " << yaml.name << "\n"
      << "format:       " << kMapFormat << " v" << kMapVersion << "\n"
      << "renderer:     " << yaml.renderer_name << " " << yaml.renderer_version << "\n"
      << "frame:        " << yaml.frame_convention << " (scale " << yaml.frame_scale << ")\n"
      << "keyframes:    " << r.keyframes_transforms
      << " in transforms.json (map.yaml: " << yaml.keyframe_count << ", source "
      << yaml.keyframe_source << ", dataset " << yaml.keyframe_dataset << ")\n"
      << "camera:       " << CameraText(transforms.camera) << "\n";
  if (transforms.bounds)
    out << "bounds:       " << Vec3Text(transforms.bounds->min) << " .. "
        << Vec3Text(transforms.bounds->max) << " m\n";
  if (!transforms.frames.empty()) {
    const double t0 = NsToSec(transforms.frames.front().timestamp_ns);
    const double t1 = NsToSec(transforms.frames.back().timestamp_ns);
    out << "time span:    " << Fmt(t1 - t0, 2) << " s\n";
  }
  YAML::Emitter e;
  e << yaml.build;
  out << "build:\n";
  std::istringstream lines(e.c_str());
  for (std::string line; std::getline(lines, line);) out << "  " << line << "\n";
  Status checksum = Status::Ok();
  if (yaml.model_file.empty()) {
    out << "model:        (none: the renderer keeps no model file)\n";
  } else {
    r.has_model = true;
    const std::string model = ResolveMapPath(map_dir, yaml.model_file);
    // info always reads the file (a cache of its own): it is the check a user runs.
    ModelChecksumCache cache;
    std::string sha;
    checksum = cache.Verify(model, yaml.model_sha256, yaml_path, &sha);
    if (sha.empty()) {
      out << "model:        " << yaml.model_file << " MISSING\n";
      checksum = DataLossError("model file '" + model + "' is missing");
    } else {
      r.checksum_actual = sha;
      r.checksum_ok = checksum.ok();
      out << "model:        " << yaml.model_file << "\n"
          << "model_sha256: "
          << (r.checksum_ok ? "OK " + sha
                            : "MISMATCH (map.yaml " + yaml.model_sha256 + ", file " + sha + ")")
          << "\n";
    }
  }
  if (r.keyframes_transforms != yaml.keyframe_count)
    out << "warning:      map.yaml says " << yaml.keyframe_count
        << " keyframes, transforms.json has " << r.keyframes_transforms << "\n";
  if (!checksum.ok()) return checksum;
  return r;
}

}  // namespace nerfvins::map
