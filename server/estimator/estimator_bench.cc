// Benchmarks of the filter back end on synthetic measurements (no images):
// the cost per image of propagation + MSCKF + SLAM + marginalization, by the
// number of SLAM features and of tracked features.
//   build/bin/estimator_bench --benchmark_filter=Backend
#include <benchmark/benchmark.h>

#include "server/estimator/synthetic.h"

namespace nerfvins::estimator {
namespace {

void BM_BackendPerImage(benchmark::State& bstate) {
  SyntheticOptions so;
  so.duration_s = 12.0;
  so.camera_rate_hz = 30.0;
  so.imu_rate_hz = 400.0;
  so.features_per_frame = static_cast<int>(bstate.range(1));
  const SyntheticDataset d = Synthesize(so);
  EstimatorOptions o;
  o.slam.max_features = static_cast<int>(bstate.range(0));
  double update_ms = 0, total_ms = 0;
  int64_t frames = 0;
  for (auto _ : bstate) {
    auto run = RunOnSynthetic(d, o, Mat15::Zero(), 1);
    if (!run.ok()) {
      bstate.SkipWithError(run.status().ToString().c_str());
      return;
    }
    // Skip the first 2 s (the window and the SLAM set fill up).
    for (size_t i = 60; i < run->outputs.size(); ++i) {
      update_ms += run->outputs[i].timings.cpu_ms.update();
      total_ms += run->outputs[i].timings.cpu_ms.total;
      ++frames;
    }
  }
  bstate.counters["update_cpu_ms_per_image"] = update_ms / std::max<int64_t>(1, frames);
  bstate.counters["total_cpu_ms_per_image"] = total_ms / std::max<int64_t>(1, frames);
}
BENCHMARK(BM_BackendPerImage)
    ->Args({0, 150})
    ->Args({25, 150})
    ->Args({50, 150})
    ->Args({50, 250})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

}  // namespace
}  // namespace nerfvins::estimator

BENCHMARK_MAIN();
