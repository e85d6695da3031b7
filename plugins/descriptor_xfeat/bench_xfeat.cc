// Per-frame cost of the XFeat extractor (the plugin's core, no ABI in between)
// on a real 752x480 EuRoC frame and a 424x240 crop-resize of it.
//
//   build/bin/bench_descriptor_xfeat --benchmark_repetitions=5
//
// Counters: preprocess_ms, forward_ms, decode_ms (the last iteration's split)
// and keypoints. Skips with an error message when ../shared is missing.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plugins/descriptor_xfeat/xfeat_extractor.h"
#include "tests/testkit/testkit.h"

namespace nerfvins::xfeat {
namespace {

void BM_XfeatExtract(benchmark::State& state) {
  const std::string model = testkit::SharedPath("models/xfeat/xfeat.onnx");
  const std::string dir = testkit::SharedPath("data/euroc_v1_01_start/mav0/cam0/data");
  if (model.empty() || dir.empty()) {
    state.SkipWithError("../shared/models/xfeat/xfeat.onnx or the EuRoC excerpt is missing");
    return;
  }
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  cv::Mat frame = cv::imread(files.front(), cv::IMREAD_GRAYSCALE);
  if (state.range(0) != frame.cols) {
    cv::resize(frame, frame,
               cv::Size(static_cast<int>(state.range(0)), static_cast<int>(state.range(1))), 0, 0,
               cv::INTER_AREA);
  }
  XfeatOptions o;
  o.model = model;
  o.max_features = 1000;
  auto x = XfeatExtractor::Create(o);
  if (!x.ok()) {
    state.SkipWithError(x.status().ToString().c_str());
    return;
  }
  size_t n = 0;
  for (auto _ : state) {
    auto f = (*x)->Extract(frame, cv::Mat(), 0);
    if (!f.ok()) {
      state.SkipWithError(f.status().ToString().c_str());
      return;
    }
    n = f->keypoints.size();
  }
  state.counters["keypoints"] = static_cast<double>(n);
  state.counters["preprocess_ms"] = (*x)->timings().preprocess_ms;
  state.counters["forward_ms"] = (*x)->timings().forward_ms;
  state.counters["decode_ms"] = (*x)->timings().decode_ms;
}
BENCHMARK(BM_XfeatExtract)
    ->Args({752, 480})
    ->Args({424, 240})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace nerfvins::xfeat

BENCHMARK_MAIN();
