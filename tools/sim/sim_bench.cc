// Benchmarks of the simulator (Google Benchmark; wall time, 1 iteration each):
//   BM_SimulateArTable60s   RunSim on 60 s of ar_table_01 at the defaults
//                           (400 Hz IMU, 30 Hz 424x240 RGB frames, mesh renderer)
//   BM_SimulateArTable60sD455  the same with --realism d455 (day lighting):
//                           renders per frame, exposure range; compare cpu_s
//                           with BM_SimulateArTable60s
//   BM_WriteScene           the default AR-table scene folder
//   BM_FitSpline            spline fit to ar_table_01 (8156 poses)
//   BM_SynthesizeImu60s     60 s of IMU at 400 Hz from the fitted spline
// Shared data: $NERFVINS_SHARED_DIR or ../shared (run from the repository root).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <ctime>
#include <filesystem>

#include "server/sensor/io.h"
#include "tools/sim/imu_synth.h"
#include "tools/sim/sim.h"

namespace {
namespace fs = std::filesystem;
using namespace nerfvins;
using namespace nerfvins::sim;

std::string TempOut(const char* name) {
  const fs::path p =
      fs::temp_directory_path() / ("nerfvins_sim_bench_" + std::to_string(::getpid())) / name;
  std::error_code ec;
  fs::remove_all(p, ec);
  return p.string();
}

void CleanUp() {
  std::error_code ec;
  fs::remove_all(fs::temp_directory_path() / ("nerfvins_sim_bench_" + std::to_string(::getpid())),
                 ec);
}

std::string Traj() { return FindSharedFile("data/trajectories/ar_table_01.txt"); }

void SimulateArTable60s(benchmark::State& state, const char* realism) {
  if (Traj().empty()) return state.SkipWithError("shared data not found (set NERFVINS_SHARED_DIR)");
  SimOptions o;
  o.realism = *RealismPreset(realism);
  if (o.realism.enabled) o.lighting = SceneLighting::kDay;
  o.trajectory_path = Traj();
  o.duration_s = 60.0;
  o.progress = false;
  o.overwrite = true;
  o.num_threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    o.out_dir = TempOut("sim60");
    const std::clock_t c0 = std::clock();  // process CPU time, all threads
    auto s = RunSim(o);
    state.counters["cpu_s_all_threads"] = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
    if (!s.ok()) return state.SkipWithError(s.status().ToString().c_str());
    state.counters["frames"] = s->num_frames;
    state.counters["imu"] = s->num_imu;
    state.counters["render_s"] = s->seconds_render;
    state.counters["frames_per_s"] = s->num_frames / s->seconds_render;
    if (s->num_renders > 0) {
      state.counters["renders_per_frame"] = static_cast<double>(s->num_renders) / s->num_frames;
      state.counters["max_exposure_ms"] = 1e3 * s->max_exposure_s;
    }
  }
  CleanUp();
}
void BM_SimulateArTable60s(benchmark::State& state) { SimulateArTable60s(state, "clean"); }
void BM_SimulateArTable60sD455(benchmark::State& state) { SimulateArTable60s(state, "d455"); }
BENCHMARK(BM_SimulateArTable60s)->Arg(2)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_SimulateArTable60sD455)
    ->Arg(2)
    ->Iterations(1)
    ->Unit(benchmark::kSecond)
    ->UseRealTime();

void BM_WriteScene(benchmark::State& state) {
  for (auto _ : state) {
    const Status s = WriteArTableScene(TempOut("scene"), SceneVariant::kDefault);
    if (!s.ok()) return state.SkipWithError(s.ToString().c_str());
  }
  CleanUp();
}
BENCHMARK(BM_WriteScene)->Iterations(2)->Unit(benchmark::kMillisecond)->UseRealTime();

std::vector<StampedPose> Poses() {
  auto p = ReadTumTrajectory(Traj());
  if (!p.ok()) return {};
  const double t0 = p->front().t_s;
  for (auto& x : *p) x.t_s -= t0;
  return *p;
}

void BM_FitSpline(benchmark::State& state) {
  if (Traj().empty()) return state.SkipWithError("shared data not found");
  const auto poses = Poses();
  for (auto _ : state) {
    auto s = SE3Spline::Fit(poses);
    if (!s.ok()) return state.SkipWithError(s.status().ToString().c_str());
    benchmark::DoNotOptimize(s->t_max());
  }
}
BENCHMARK(BM_FitSpline)->Iterations(3)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SynthesizeImu60s(benchmark::State& state) {
  if (Traj().empty()) return state.SkipWithError("shared data not found");
  auto spline = SE3Spline::Fit(Poses());
  if (!spline.ok()) return state.SkipWithError(spline.status().ToString().c_str());
  ImuSynthOptions o;
  o.noise.gyro_noise_density = 2e-4;
  o.noise.accel_noise_density = 2e-3;
  for (auto _ : state) {
    auto out = SynthesizeImu(*spline, 0, 0, 60'000'000'000, o);
    if (!out.ok()) return state.SkipWithError(out.status().ToString().c_str());
    benchmark::DoNotOptimize(out->imu.back().gyro);
  }
}
BENCHMARK(BM_SynthesizeImu60s)->Iterations(5)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
