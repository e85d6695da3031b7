// Per-frame cost of the KLT front end at 424x240 with 200 features.
//
//   build/bin/frontend_bench_tracker [--benchmark_filter=...]
//
// One benchmark iteration = one KltTracker::Track() call. Besides Google
// Benchmark's mean, each case reports per-frame percentiles:
//   median_ms, p95_ms          wall time (TrackerStats::ms);
//   cpu_median_ms, cpu_p95_ms  CPU time of the calling thread
//                              (CLOCK_THREAD_CPUTIME_ID): all the work with
//                              threads:1, immune to other processes' load;
//                              with threads:0 OpenCV's pool threads are not
//                              counted, so read wall time there;
// and the average numbers of tracked / new features per frame.
//
// Sequences (both played forwards then backwards, so the motion stays
// continuous while the benchmark loops):
//   Synthetic  a seeded texture under a smooth homography motion (up to
//              ~4 px/frame translation, 0.5 deg/frame rotation, zoom).
//   Euroc      the 95 real frames of ../shared/data/euroc_v1_01_start,
//              resized to 424x240 (INTER_AREA), camera resized accordingly.
// Arguments: /window_size/threads (threads = cv::setNumThreads; 0 = OpenCV's
// default pool).
#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "server/estimator/frontend/klt_tracker.h"
#include "server/estimator/frontend/synthetic_images.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

constexpr int kW = 424;
constexpr int kH = 240;

struct Sequence {
  Camera camera;
  std::vector<cv::Mat> frames;
  std::string error;
};

std::vector<cv::Mat> PingPong(std::vector<cv::Mat> frames) {
  for (int k = static_cast<int>(frames.size()) - 2; k > 0; --k) frames.push_back(frames[k]);
  return frames;
}

const Sequence& SyntheticSequence() {
  static const Sequence seq = [] {
    Sequence s;
    s.camera =
        Camera::Create(kW, kH, 215.0, 215.0, 211.5, 119.5, DistortionModel::kNone, Vec4::Zero())
            .value();
    constexpr int kMargin = 160;
    const cv::Mat texture = frontend_testing::MakeTexture(kW + 2 * kMargin, kH + 2 * kMargin, 99);
    std::vector<cv::Mat> frames;
    for (int k = 0; k < 100; ++k) {
      const double phase = 2.0 * M_PI * k / 100.0;
      const cv::Matx33d H = frontend_testing::SimilarityAbout(
          cv::Point2d(211.5, 119.5), 0.08 * std::sin(phase), 1.0 + 0.05 * std::sin(2 * phase),
          cv::Point2d(60.0 * std::sin(phase), 25.0 * std::sin(2 * phase)));
      frames.push_back(
          frontend_testing::WarpView(texture, H, cv::Point2d(kMargin, kMargin), cv::Size(kW, kH)));
    }
    s.frames = PingPong(std::move(frames));
    return s;
  }();
  return seq;
}

const Sequence& EurocSequence() {
  static const Sequence seq = [] {
    Sequence s;
    const std::string dir = testkit::SharedPath("data/euroc_v1_01_start/mav0/cam0");
    if (dir.empty()) {
      s.error = "shared data data/euroc_v1_01_start not found under " + testkit::SharedDir();
      return s;
    }
    const Camera full =
        Camera::Create(752, 480, 458.654, 457.296, 367.215, 248.375, DistortionModel::kRadtan,
                       Vec4(-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05))
            .value();
    s.camera = full.Resized(kW, kH);
    std::ifstream csv(dir + "/data.csv");
    std::string line;
    std::vector<cv::Mat> frames;
    while (std::getline(csv, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::string name = line.substr(line.find(',') + 1);
      while (!name.empty() && (name.back() == '\r' || name.back() == ' ')) name.pop_back();
      const cv::Mat image = cv::imread(dir + "/data/" + name, cv::IMREAD_GRAYSCALE);
      if (image.empty()) {
        s.error = "cannot read " + dir + "/data/" + name;
        return s;
      }
      cv::Mat small;
      cv::resize(image, small, cv::Size(kW, kH), 0, 0, cv::INTER_AREA);
      frames.push_back(small);
    }
    s.frames = PingPong(std::move(frames));
    return s;
  }();
  return seq;
}

double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * v.size()))];
}

void RunTracker(benchmark::State& state, const Sequence& seq) {
  if (!seq.error.empty()) {
    state.SkipWithError(seq.error.c_str());
    return;
  }
  const int threads_before = cv::getNumThreads();
  if (state.range(1) > 0) cv::setNumThreads(static_cast<int>(state.range(1)));
  KltTrackerOptions options;
  options.window_size = static_cast<int>(state.range(0));
  auto tracker = KltTracker::Create(seq.camera, options);
  if (!tracker.ok()) {
    state.SkipWithError(tracker.status().ToString().c_str());
    return;
  }
  // Warm-up: the first image only detects.
  int64_t t_ns = 1;
  if (!(*tracker)->Track(t_ns, seq.frames[0]).ok()) {
    state.SkipWithError("first Track() failed");
    return;
  }
  std::vector<double> ms;
  std::vector<double> cpu_ms;
  double tracked = 0;
  double fresh = 0;
  size_t k = 1;
  for (auto _ : state) {
    const double cpu_start = ThreadCpuMs();
    auto stats = (*tracker)->Track(++t_ns, seq.frames[k]);
    cpu_ms.push_back(ThreadCpuMs() - cpu_start);
    if (!stats.ok()) {
      state.SkipWithError(stats.status().ToString().c_str());
      break;
    }
    ms.push_back(stats->ms);
    tracked += stats->num_tracked;
    fresh += stats->num_new;
    k = (k + 1) % seq.frames.size();
    // Keep the database the size the filter keeps it (~11 clones).
    if (t_ns > 11) (*tracker)->database()->RemoveObservationsBefore(t_ns - 11);
  }
  cv::setNumThreads(threads_before);
  if (ms.empty()) return;
  state.counters["median_ms"] = Percentile(ms, 0.5);
  state.counters["p95_ms"] = Percentile(ms, 0.95);
  state.counters["cpu_median_ms"] = Percentile(cpu_ms, 0.5);
  state.counters["cpu_p95_ms"] = Percentile(cpu_ms, 0.95);
  state.counters["tracked"] = tracked / ms.size();
  state.counters["new"] = fresh / ms.size();
}

void BM_TrackSynthetic(benchmark::State& state) { RunTracker(state, SyntheticSequence()); }
void BM_TrackEuroc(benchmark::State& state) { RunTracker(state, EurocSequence()); }

BENCHMARK(BM_TrackSynthetic)
    ->ArgsProduct({{15, 21}, {0, 1}})
    ->ArgNames({"window", "threads"})
    ->Iterations(600)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TrackEuroc)
    ->ArgsProduct({{15, 21}, {0, 1}})
    ->ArgNames({"window", "threads"})
    ->Iterations(600)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace nerfvins

BENCHMARK_MAIN();
