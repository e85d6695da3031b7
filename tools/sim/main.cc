// nerfvins-sim: simulate an EuRoC/ASL dataset (IMU + rendered camera + ground
// truth) of the AR-table world along a TUM trajectory. See tools/sim/sim.h.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <sstream>
#include <string>

#include "tools/sim/sim.h"

namespace {

// "424x240" -> (424, 240).
bool ParseResolution(const std::string& s, int* w, int* h) {
  const size_t x = s.find_first_of("xX");
  if (x == std::string::npos) return false;
  try {
    size_t pos = 0;
    *w = std::stoi(s.substr(0, x), &pos);
    if (pos != x) return false;
    const std::string hs = s.substr(x + 1);
    *h = std::stoi(hs, &pos);
    return pos == hs.size();
  } catch (...) {
    return false;
  }
}

// "0.01,0,-0.02" -> Vec3.
bool ParseVec3(const std::string& s, nerfvins::Vec3* v) {
  std::istringstream is(s);
  char c1 = 0, c2 = 0;
  double a = 0, b = 0, d = 0;
  if (!(is >> a >> c1 >> b >> c2 >> d) || c1 != ',' || c2 != ',') return false;
  is >> std::ws;
  if (!is.eof()) return false;
  *v = nerfvins::Vec3(a, b, d);
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  using nerfvins::sim::SimOptions;
  SimOptions o;
  CLI::App app{
      "nerfvins-sim: simulate an EuRoC/ASL dataset of the AR-table world.\n"
      "Fits a cumulative cubic B-spline (SO(3) x R^3) to a TUM trajectory of the IMU,\n"
      "synthesizes IMU samples from its analytic derivatives (Kalibr noise model) and\n"
      "renders camera frames with the mesh renderer plugin. Same seed => same bytes.\n"
      "Writes DIR/mav0/{imu0,cam0,state_groundtruth_estimate0}, DIR/kalibr_imucam_chain.yaml,\n"
      "DIR/kalibr_imu_chain.yaml, DIR/scene/ and DIR/sim_summary.yaml.\n"
      "--realism d455|phone adds what makes real data hard (auto-exposure, motion blur,\n"
      "rolling shutter, sensor noise, vignetting, JPEG; IMU biases, scale, misalignment,\n"
      "quantization, jitter; a perturbed calibration) and writes the truth to DIR/truth/.\n"
      "--compare-frame T --out X.png renders the pose at T seconds clean and realistic\n"
      "(day / evening / lamp) side by side."};
  std::string resolution = "424x240";
  std::string scene = "default";
  std::string realism = "clean", realism_config, lighting;
  double compare_frame = -1.0;
  std::string bias_gyro, bias_accel;
  bool no_imu_noise = false, no_bias_walk = false, quiet = false;
  app.add_option("--trajectory", o.trajectory_path,
                 "TUM trajectory of the IMU in the world (t x y z qx qy qz qw, seconds), or an "
                 "ASL ground-truth CSV")
      ->check(CLI::ExistingFile);
  app.add_option("--out", o.out_dir,
                 "output folder (created); with --compare-frame the PNG file to write")
      ->required();
  app.add_option("--realism", realism,
                 "camera / IMU / calibration realism: clean (the ideal sensors, as before) | d455 "
                 "(the AR-table RealSense D455 rig) | phone (rolling-shutter handheld)")
      ->capture_default_str();
  app.add_option("--realism-config", realism_config,
                 "YAML overriding realism values (keys: tools/sim/realism.h, README.md)")
      ->check(CLI::ExistingFile);
  app.add_option("--lighting", lighting,
                 "scene lighting: flat (per-triangle shading, the clean default) | day (default "
                 "with realism; the mapping run's) | evening | lamp");
  app.add_option("--compare-frame", compare_frame,
                 "render the pose at this time (s from the trajectory start) clean and realistic "
                 "(day, evening, lamp) side by side into the PNG --out, then exit");
  app.add_flag("--overwrite", o.overwrite,
               "if DIR already holds mav0/ or scene/, delete those first (else it is an error)");
  app.add_option("--cam-calib", o.cam_calib_path,
                 "Kalibr camchain YAML (default: <shared>/" +
                     std::string(nerfvins::sim::kDefaultCamCalibRel) + ")")
      ->check(CLI::ExistingFile);
  app.add_option("--imu-calib", o.imu_calib_path,
                 "Kalibr IMU YAML (default: <shared>/" +
                     std::string(nerfvins::sim::kDefaultImuCalibRel) + ")")
      ->check(CLI::ExistingFile);
  app.add_option("--start", o.start_s, "crop start, seconds from the trajectory start")
      ->capture_default_str();
  app.add_option("--duration", o.duration_s, "seconds to simulate (<= 0: to the end)")
      ->capture_default_str();
  app.add_option("--imu-rate", o.imu_rate_hz, "IMU rate, Hz")->capture_default_str();
  app.add_option("--cam-rate", o.cam_rate_hz, "camera rate, Hz")->capture_default_str();
  app.add_option("--resolution", resolution, "image size WxH (the calibration is scaled)")
      ->capture_default_str();
  app.add_option("--scene", scene, "scene variant: default | whiteboard | table_moved")
      ->capture_default_str();
  app.add_flag("--scene-only", o.scene_only, "only write DIR/scene/ (no trajectory needed)");
  app.add_option("--seed", o.seed, "seed of the IMU and image noise")->capture_default_str();
  app.add_flag("--no-imu-noise", no_imu_noise, "no IMU white noise");
  app.add_flag("--no-bias-walk", no_bias_walk, "constant IMU biases (no random walk)");
  app.add_option("--bias-gyro", bias_gyro, "initial gyro bias 'x,y,z' rad/s (default 0,0,0)");
  app.add_option("--bias-accel", bias_accel, "initial accel bias 'x,y,z' m/s^2 (default 0,0,0)");
  app.add_option("--image-noise", o.image_noise_sigma, "image noise std, gray levels")
      ->capture_default_str();
  app.add_flag("--gray", o.gray, "write grey PNGs (default RGB)");
  app.add_option("--png-compression", o.png_compression, "PNG compression level 0-9")
      ->capture_default_str();
  app.add_option("--knot-spacing", o.spline.knot_spacing_s, "spline knot spacing, s")
      ->capture_default_str();
  app.add_option("--renderer", o.renderer, "renderer plugin name or path")->capture_default_str();
  app.add_option("--plugin-dir", o.plugin_dirs, "extra plugin directory (repeatable)");
  app.add_option("--threads", o.num_threads, "render threads (output does not depend on it)")
      ->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  if (!ParseResolution(resolution, &o.width, &o.height)) {
    std::fprintf(stderr, "nerfvins-sim: --resolution must be WxH (e.g. 424x240), got '%s'\n",
                 resolution.c_str());
    return 2;
  }
  auto variant = nerfvins::sim::ParseSceneVariant(scene);
  if (!variant.ok()) {
    std::fprintf(stderr, "nerfvins-sim: --scene: %s\n", variant.status().message().c_str());
    return 2;
  }
  o.scene = *variant;
  auto preset = nerfvins::sim::RealismPreset(realism);
  if (!preset.ok()) {
    std::fprintf(stderr, "nerfvins-sim: --realism: %s\n", preset.status().message().c_str());
    return 2;
  }
  o.realism = *preset;
  if (!realism_config.empty()) {
    if (!o.realism.enabled) {
      std::fprintf(stderr,
                   "nerfvins-sim: --realism-config needs --realism d455 or phone (clean has no "
                   "realism to configure)\n");
      return 2;
    }
    const nerfvins::Status st = nerfvins::sim::ApplyRealismYamlFile(realism_config, &o.realism);
    if (!st.ok()) {
      std::fprintf(stderr, "nerfvins-sim: --realism-config: %s\n", st.message().c_str());
      return 2;
    }
    o.realism_config_path = realism_config;
  }
  if (lighting.empty()) lighting = o.realism.enabled ? "day" : "flat";
  auto light = nerfvins::sim::ParseSceneLighting(lighting);
  if (!light.ok()) {
    std::fprintf(stderr, "nerfvins-sim: --lighting: %s\n", light.status().message().c_str());
    return 2;
  }
  o.lighting = *light;
  if (!bias_gyro.empty() && !ParseVec3(bias_gyro, &o.initial_bias_gyro)) {
    std::fprintf(stderr, "nerfvins-sim: --bias-gyro must be 'x,y,z', got '%s'\n",
                 bias_gyro.c_str());
    return 2;
  }
  if (!bias_accel.empty() && !ParseVec3(bias_accel, &o.initial_bias_accel)) {
    std::fprintf(stderr, "nerfvins-sim: --bias-accel must be 'x,y,z', got '%s'\n",
                 bias_accel.c_str());
    return 2;
  }
  o.imu_white_noise = !no_imu_noise;
  o.imu_bias_walk = !no_bias_walk;
  o.progress = !quiet;
  if (compare_frame >= 0.0) {
    if (o.trajectory_path.empty()) {
      std::fprintf(stderr, "nerfvins-sim: --compare-frame needs --trajectory\n");
      return 2;
    }
    const nerfvins::Status st = nerfvins::sim::RenderComparison(o, compare_frame, o.out_dir);
    if (!st.ok()) {
      std::fprintf(stderr, "nerfvins-sim: error: %s\n", st.ToString().c_str());
      return 1;
    }
    std::fprintf(stderr, "nerfvins-sim: wrote %s\n", o.out_dir.c_str());
    return 0;
  }
  if (!o.scene_only && o.trajectory_path.empty()) {
    std::fprintf(stderr, "nerfvins-sim: --trajectory is required (or use --scene-only)\n");
    return 2;
  }

  auto summary = nerfvins::sim::RunSim(o);
  if (!summary.ok()) {
    std::fprintf(stderr, "nerfvins-sim: error: %s\n", summary.status().ToString().c_str());
    return 1;
  }
  std::fprintf(stderr, "%s", summary->BriefReport().c_str());
  return 0;
}
