// Benchmark of the mesh renderer plugin through its C ABI (dlopen of the
// built libnerfvins_renderer_mesh.so and its vtable, as a host calls it):
// median milliseconds per 424x240 frame (D455 radtan calibration scaled by
// 0.5). Only the SDK is used (nerfvins/sdk/abi_conversions.h).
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
#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/sdk/abi_conversions.h"
#include "plugins/renderer_mesh/test_scene.h"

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

/// The plugin's renderer vtable (the library stays loaded for the process).
const nv_renderer_vtable_v1* MeshVtable(std::string* error) {
  static void* lib = dlopen(NERFVINS_MESH_PLUGIN, RTLD_NOW | RTLD_LOCAL);
  if (lib == nullptr) {
    *error = std::string("dlopen ") + NERFVINS_MESH_PLUGIN + ": " + dlerror();
    return nullptr;
  }
  auto entry = reinterpret_cast<nv_plugin_entry_v1_fn>(dlsym(lib, NV_PLUGIN_ENTRY_V1));
  nv_plugin_v1 info{};
  info.struct_size = sizeof(info);
  if (entry == nullptr || entry(&info) != 0 || info.renderer == nullptr) {
    *error = std::string(NERFVINS_MESH_PLUGIN) + " is not a renderer plugin";
    return nullptr;
  }
  return info.renderer;
}

void BM_RenderMesh424x240(benchmark::State& state) {
  const int threads = static_cast<int>(state.range(0));
  if (SceneDir().empty()) {
    state.SkipWithError("no scene");
    return;
  }
  std::string error;
  const nv_renderer_vtable_v1* vt = MeshVtable(&error);
  if (vt == nullptr) {
    state.SkipWithError(error.c_str());
    return;
  }
  const std::string config =
      "scene_dir: " + SceneDir() + "\nthreads: " + std::to_string(threads) + "\n";
  void* handle = nullptr;
  if (vt->create(config.c_str(), &handle) != NV_OK) {
    state.SkipWithError(vt->last_error(nullptr));
    return;
  }
  const nv_camera cam = ToNvCamera(D455Half());
  std::vector<nv_pose> poses;
  for (const SE3d& T : OrbitPoses(72)) poses.push_back(ToNvPose(T));
  nv_render_result out{};
  const auto t0 = std::chrono::steady_clock::now();
  if (vt->render(handle, &poses[0], &cam, &out) != NV_OK) {  // builds the camera ray cache
    state.SkipWithError(vt->last_error(handle));
    vt->destroy(handle);
    return;
  }
  const double first_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::vector<double> ms;
  size_t i = 0;
  for (auto _ : state) {
    const auto a = std::chrono::steady_clock::now();
    const nv_status rc = vt->render(handle, &poses[i++ % poses.size()], &cam, &out);
    const auto b = std::chrono::steady_clock::now();
    if (rc != NV_OK) {
      state.SkipWithError(vt->last_error(handle));
      break;
    }
    benchmark::DoNotOptimize(out.rgb);
    ms.push_back(std::chrono::duration<double, std::milli>(b - a).count());
  }
  vt->destroy(handle);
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
