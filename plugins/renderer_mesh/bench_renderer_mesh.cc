// Benchmark of the mesh renderer plugin through the plugin host: median
// milliseconds per 424x240 frame (D455 radtan calibration scaled by 0.5).
//
// Scene: $NERFVINS_BENCH_SCENE_DIR (a scene folder with scene.yaml, e.g. the
// simulator's AR-table scene) if set; otherwise a generated room + table +
// objects scene of comparable complexity (test_scene::ArTableLikeScene,
// ~9.5k textured triangles) written to a temp folder.
// The camera orbits the table (radius 1.8 m, height 1.4 m) looking at it.
//
//   bench_renderer_mesh                               # threads = 1, 2
//   NERFVINS_BENCH_SCENE_DIR=/path/scene bench_renderer_mesh
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "plugins/renderer_mesh/test_scene.h"
#include "server/plugin_host/plugin_host.h"

namespace nerfvins {
namespace {

namespace fs = std::filesystem;

const std::string& SceneDir() {
  static const std::string dir = [] {
    if (const char* env = std::getenv("NERFVINS_BENCH_SCENE_DIR"); env && *env)
      return std::string(env);
    const fs::path d =
        fs::temp_directory_path() / ("nerfvins_bench_scene_" + std::to_string(getpid()));
    const Status s = mesh::test_scene::WriteScene(d.string(), mesh::test_scene::ArTableLikeScene());
    if (!s.ok()) {
      std::cerr << "cannot write the benchmark scene: " << s.ToString() << "\n";
      return std::string();
    }
    std::atexit([] {
      std::error_code ec;
      fs::remove_all(
          fs::temp_directory_path() / ("nerfvins_bench_scene_" + std::to_string(getpid())), ec);
    });
    return d.string();
  }();
  return dir;
}

Camera D455Half() {
  return Camera::Create(848, 480, 416.85223429743274, 414.92069080087543, 421.02459311003213,
                        237.76180565241077, DistortionModel::kRadtan,
                        Vec4(-0.045761895748285604, 0.03423951132164367, -0.00040139057556727315,
                             0.000431371425853453))
      ->Scaled(0.5);
}

std::vector<SE3d> OrbitPoses(int n) {
  std::vector<SE3d> poses;
  const Vec3 target(0, 0, 0.75);
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    const Vec3 p(1.8 * std::cos(a), 1.8 * std::sin(a), 1.4);
    const Vec3 z = (target - p).normalized();
    const Vec3 x = z.cross(Vec3(0, 0, 1)).normalized();
    Mat3 R;
    R.col(0) = x, R.col(1) = z.cross(x), R.col(2) = z;
    poses.emplace_back(R, p);
  }
  return poses;
}

void BM_RenderMesh424x240(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  if (SceneDir().empty()) {
    state.SkipWithError("no scene");
    return;
  }
  PluginHost host;
  Result<std::unique_ptr<PluginRenderer>> renderer = host.CreateRenderer(
      "mesh", "scene_dir: " + SceneDir() + "\nthreads: " + std::to_string(threads) + "\n");
  if (!renderer.ok()) {
    state.SkipWithError(renderer.status().ToString().c_str());
    return;
  }
  const Camera cam = D455Half();
  const std::vector<SE3d> poses = OrbitPoses(72);
  const auto t0 = std::chrono::steady_clock::now();
  if (!(*renderer)->Render(poses[0], cam).ok()) {  // first frame builds the camera ray cache
    state.SkipWithError("render failed");
    return;
  }
  const double first_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::vector<double> ms;
  size_t i = 0;
  for (auto _ : state) {
    const auto a = std::chrono::steady_clock::now();
    Result<RenderedView> v = (*renderer)->Render(poses[i++ % poses.size()], cam);
    const auto b = std::chrono::steady_clock::now();
    if (!v.ok()) {
      state.SkipWithError(v.status().ToString().c_str());
      return;
    }
    benchmark::DoNotOptimize(v->rgb.data);
    ms.push_back(std::chrono::duration<double, std::milli>(b - a).count());
  }
  std::sort(ms.begin(), ms.end());
  state.counters["median_ms"] = ms.empty() ? 0.0 : ms[ms.size() / 2];
  state.counters["p90_ms"] = ms.empty() ? 0.0 : ms[ms.size() * 9 / 10];
  state.counters["first_frame_ms"] = first_ms;
}
BENCHMARK(BM_RenderMesh424x240)
    ->Arg(1)
    ->Arg(2)
    ->ArgName("threads")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace
}  // namespace nerfvins

BENCHMARK_MAIN();
