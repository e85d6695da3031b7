// Cost of the map matcher (server/estimator/map/matcher.h) at the sizes the
// map update meets: up to 1000 live x 1000 rendered features.
//
//   build/bin/bench_matcher --benchmark_repetitions=15
//                           --benchmark_report_aggregates_only=true
//
// Cases (/n_query/n_train/threads; threads as MatcherOptions::threads,
// 0 = OpenCV's pool size):
//   BM_MatchOrb        32-byte binary descriptors (ORB), Hamming
//   BM_MatchAkaze      61-byte binary descriptors (AKAZE MLDB), Hamming
//   BM_MatchXfeat      64 floats, unit norm (XFeat), L2
//   BM_MatchSift       128 floats, unit norm (SIFT-like), L2
//   BM_EpipolarCheck   the known-pose check of 1000 correspondences
// The descriptors are random, with 60 % of the queries perturbed copies of
// train rows; brute force cost does not depend on the content. Ratio test and
// mutual check are on (the defaults).
#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <random>

#include "server/estimator/map/matcher.h"

namespace nerfvins {
namespace {

struct Sets {
  cv::Mat query, train;
};

Sets MakeBinary(int nq, int nt, int bytes) {
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> byte(0, 255), bit(0, bytes * 8 - 1);
  Sets s;
  s.train.create(nt, bytes, CV_8U);
  s.query.create(nq, bytes, CV_8U);
  for (int i = 0; i < nt; ++i)
    for (int j = 0; j < bytes; ++j) s.train.at<uint8_t>(i, j) = static_cast<uint8_t>(byte(rng));
  for (int i = 0; i < nq; ++i) {
    if (i < nt && i % 5 < 3) {
      s.train.row(i).copyTo(s.query.row(i));
      for (int k = 0; k < bytes; ++k) {
        const int b = bit(rng);
        s.query.at<uint8_t>(i, b / 8) ^= static_cast<uint8_t>(1u << (b % 8));
      }
    } else {
      for (int j = 0; j < bytes; ++j) s.query.at<uint8_t>(i, j) = static_cast<uint8_t>(byte(rng));
    }
  }
  return s;
}

Sets MakeFloat(int nq, int nt, int dim) {
  const float noise = 0.25f / std::sqrt(static_cast<float>(dim));  // |noise| ~ 0.25
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0.f, 1.f);
  Sets s;
  s.train.create(nt, dim, CV_32F);
  s.query.create(nq, dim, CV_32F);
  for (int i = 0; i < nt; ++i) {
    for (int j = 0; j < dim; ++j) s.train.at<float>(i, j) = g(rng);
    cv::normalize(s.train.row(i), s.train.row(i));
  }
  for (int i = 0; i < nq; ++i) {
    for (int j = 0; j < dim; ++j)
      s.query.at<float>(i, j) =
          (i < nt && i % 5 < 3 ? s.train.at<float>(i, j) : g(rng)) + noise * g(rng);
    cv::normalize(s.query.row(i), s.query.row(i));
  }
  return s;
}

void Run(benchmark::State& state, const Sets& s, int norm) {
  MatcherOptions o;
  o.threads = static_cast<int>(state.range(2));
  size_t matches = 0;
  for (auto _ : state) {
    auto m = MatchDescriptors(s.query, s.train, norm, o);
    if (!m.ok()) {
      state.SkipWithError(m.status().ToString().c_str());
      return;
    }
    matches = m->size();
    benchmark::DoNotOptimize(m->data());
  }
  state.counters["matches"] = static_cast<double>(matches);
  state.counters["pairs_per_s"] =
      benchmark::Counter(static_cast<double>(s.query.rows) * s.train.rows,
                         benchmark::Counter::kIsIterationInvariantRate);
}

void BM_MatchOrb(benchmark::State& state) {
  const Sets s = MakeBinary(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 32);
  Run(state, s, cv::NORM_HAMMING);
}
void BM_MatchAkaze(benchmark::State& state) {
  const Sets s = MakeBinary(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 61);
  Run(state, s, cv::NORM_HAMMING);
}
void BM_MatchXfeat(benchmark::State& state) {
  const Sets s = MakeFloat(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 64);
  Run(state, s, cv::NORM_L2);
}
void BM_MatchSift(benchmark::State& state) {
  const Sets s = MakeFloat(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)), 128);
  Run(state, s, cv::NORM_L2);
}

void BM_EpipolarCheck(benchmark::State& state) {
  const Camera c = *Camera::Create(640, 480, 460.0, 455.0, 322.0, 241.0, DistortionModel::kRadtan,
                                   Vec4(-0.28, 0.07, 2e-4, -1e-4));
  const SE3d T(ExpQuat(Vec3(0.01, 0.02, 0.0)), Vec3(0.1, 0.0, 0.0));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(0, 639), uy(0, 479);
  std::vector<Vec2> a, b;
  for (int i = 0; i < state.range(0); ++i) {
    a.emplace_back(ux(rng), uy(rng));
    b.emplace_back(ux(rng), uy(rng));
  }
  for (auto _ : state) {
    auto r = CheckEpipolarKnownPose(a, c, b, c, T);
    benchmark::DoNotOptimize(r.ok());
  }
}

void Sizes(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    b->Args({500, 500, threads});
    b->Args({1000, 1000, threads});
  }
  b->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_MatchOrb)->Apply(Sizes);
BENCHMARK(BM_MatchAkaze)->Apply(Sizes);
BENCHMARK(BM_MatchXfeat)->Apply(Sizes);
BENCHMARK(BM_MatchSift)->Apply(Sizes);
BENCHMARK(BM_EpipolarCheck)->Arg(1000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace nerfvins

BENCHMARK_MAIN();
