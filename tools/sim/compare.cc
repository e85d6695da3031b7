// RenderComparison (tools/sim/sim.h): one pose through the clean camera and
// the realistic camera under three lightings, side by side.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "server/plugin_host/plugin_host.h"
#include "tools/sim/camera_model.h"
#include "tools/sim/random.h"
#include "tools/sim/sim.h"

namespace nerfvins::sim {
namespace fs = std::filesystem;
namespace {

/// Removes a folder when it goes out of scope.
struct TempDir {
  fs::path path;
  ~TempDir() {
    std::error_code ec;
    if (!path.empty()) fs::remove_all(path, ec);
  }
};

std::string Fixed(double v, int digits) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(digits);
  os << v;
  return os.str();
}

/// The panel with a label bar on top (BGR).
cv::Mat Labelled(const cv::Mat& rgb, const std::string& label) {
  constexpr int kBar = 22;
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  cv::Mat panel(bgr.rows + kBar, bgr.cols, CV_8UC3, cv::Scalar(32, 32, 32));
  bgr.copyTo(panel(cv::Rect(0, kBar, bgr.cols, bgr.rows)));
  cv::putText(panel, label, cv::Point(6, 16), cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
  return panel;
}

}  // namespace

namespace {
Status RenderComparisonImpl(const SimOptions& o, double t_s, const std::string& png_path);
}  // namespace

Status RenderComparison(const SimOptions& o, double t_s, const std::string& png_path) {
  try {
    return RenderComparisonImpl(o, t_s, png_path);
  } catch (const std::exception& e) {
    return InternalError(std::string("compare: ") + e.what());
  }
}

namespace {
Status RenderComparisonImpl(const SimOptions& o, double t_s, const std::string& png_path) {
  if (o.trajectory_path.empty())
    return InvalidArgumentError("compare: sim.trajectory_path is required");
  if (png_path.size() < 5 || png_path.substr(png_path.size() - 4) != ".png")
    return InvalidArgumentError("compare: the output must be a .png file, got '" + png_path + "'");
  NV_ASSIGN_OR_RETURN(SimInputs in, LoadSimInputs(o));
  const SE3Spline& spline = in.spline;
  // The realistic camera: the configured realism, or d455 when clean.
  RealismOptions real = o.realism;
  if (!real.enabled) {
    NV_ASSIGN_OR_RETURN(real, RealismPreset("d455"));
  }
  const double margin =
      0.5 * (real.camera.exposure.max_exposure_ms + real.camera.rolling_shutter.readout_ms) * 1e-3;
  if (!(t_s - margin >= spline.t_min() && t_s + margin <= spline.t_max()))
    return OutOfRangeError("compare: t = " + Fixed(t_s, 3) + " s is outside [" +
                           Fixed(spline.t_min() + margin, 3) + ", " +
                           Fixed(spline.t_max() - margin, 3) + "] s of " + o.trajectory_path);

  TempDir tmp;
  tmp.path = fs::temp_directory_path() /
             ("nerfvins-sim-compare-" + std::to_string(::getpid()) + "-" +
              std::to_string(static_cast<uint64_t>(DeriveSeed(o.seed, 77) & 0xffffff)));
  std::error_code ec;
  fs::create_directories(tmp.path, ec);
  if (ec) return InternalError("compare: cannot create " + tmp.path.string() + ": " + ec.message());

  struct Panel {
    std::string title;
    SceneLighting lighting;
    bool realistic;
  };
  const Panel panels[4] = {{"clean", SceneLighting::kFlat, false},
                           {real.preset + ", day", SceneLighting::kDay, true},
                           {real.preset + ", evening", SceneLighting::kEvening, true},
                           {real.preset + ", lamp", SceneLighting::kLamp, true}};
  Scene scene;
  try {
    scene = BuildArTableScene(o.scene);
  } catch (const std::exception& e) {
    return InternalError(std::string("compare: building the scene: ") + e.what());
  }
  PluginHostOptions host_options;
  host_options.search_dirs = o.plugin_dirs;
  const PluginHost host(host_options);
  const RealismDraw draw = DrawRealism(real, o.seed);
  RealisticCamera camera(real, draw, in.calib.camera, in.calib.T_imu_cam, spline);

  std::vector<cv::Mat> images;
  std::vector<std::string> labels;
  for (const Panel& p : panels) {
    if (o.progress) {
      std::fprintf(stderr, "[nerfvins-sim] compare: %s (writing the scene, rendering)\n",
                   p.title.c_str());
      std::fflush(stderr);
    }
    const fs::path dir = tmp.path / SceneLightingName(p.lighting);
    ApplySceneLighting(p.lighting, &scene);
    NV_RETURN_IF_ERROR(WriteScene(scene, dir.string()).WithContext("compare"));
    auto renderer =
        host.CreateRenderer(o.renderer, "scene_dir: \"" + dir.string() +
                                            "\"\nthreads: " + std::to_string(o.num_threads) + "\n");
    if (!renderer.ok()) return renderer.status().WithContext("compare: renderer");
    if (!p.realistic) {
      NV_ASSIGN_OR_RETURN(const SE3d T_world_imu, spline.Pose(t_s));
      NV_ASSIGN_OR_RETURN(RenderedView view,
                          (*renderer)->Render(T_world_imu * in.calib.T_imu_cam, in.calib.camera));
      images.push_back(view.rgb);
      labels.push_back(p.title + " (flat shading, ideal camera)");
      continue;
    }
    double near_depth = 0.0;
    NV_ASSIGN_OR_RETURN(const ExposureSetting setting,
                        camera.Preroll(**renderer, t_s, &near_depth));
    NV_ASSIGN_OR_RETURN(RealisticFrame f, camera.Render(**renderer, t_s, setting, near_depth,
                                                        DeriveSeed(draw.frame_noise_seed, 0)));
    images.push_back(f.rgb);
    labels.push_back(p.title + ": " + Fixed(setting.exposure_s * 1e3, 1) + " ms, gain " +
                     Fixed(setting.gain, 2) + ", " + std::to_string(f.plan.times.size()) +
                     " sub-samples");
  }
  // 2 x 2 panels, then a 3x zoom of the image centre: clean | realistic day.
  std::vector<cv::Mat> tiles;
  for (size_t i = 0; i < images.size(); ++i) tiles.push_back(Labelled(images[i], labels[i]));
  cv::Mat top, middle, grid;
  cv::hconcat(tiles[0], tiles[1], top);
  cv::hconcat(tiles[2], tiles[3], middle);
  const int W = images[0].cols, H = images[0].rows;
  const cv::Rect crop(W / 2 - W / 6, H / 2 - H / 6, W / 3, H / 3);
  std::vector<cv::Mat> zooms;
  for (int i = 0; i < 2; ++i) {
    cv::Mat z;
    cv::resize(images[i](crop), z, cv::Size(W, H), 0, 0, cv::INTER_NEAREST);
    zooms.push_back(
        Labelled(z, "3x zoom of the centre: " + std::string(i == 0 ? "clean" : panels[1].title)));
  }
  cv::Mat bottom;
  cv::hconcat(zooms[0], zooms[1], bottom);
  cv::vconcat(std::vector<cv::Mat>{top, middle, bottom}, grid);
  try {
    if (!cv::imwrite(png_path, grid)) return InternalError("compare: cannot write " + png_path);
  } catch (const cv::Exception& e) {
    return InternalError("compare: cannot write " + png_path + ": " + e.what());
  }
  return Status::Ok();
}
}  // namespace

}  // namespace nerfvins::sim
