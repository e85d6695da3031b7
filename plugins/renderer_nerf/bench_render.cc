// Benchmarks of the nerf renderer (Google Benchmark; not run by ctest).
//
//   renderer_nerf_bench_render [--benchmark_filter=...]
//
// Kernels (random model): hash encoding, density / colour MLP forward.
// Render: median ms per frame at 212x120 and 424x240 of a trained model:
// $NERFVINS_BENCH_NERF_MAP (a map folder with model.nvnerf and
// transforms.json), else a synthetic room (synthetic_scene.h) trained in the
// set-up with the demo preset (a few minutes, once per process). Counters:
// cpu ms per stage (march, encode, density, colour, composite; baked: all of
// the baked render) and samples per ray. Arg "baked": 0 = render.mode exact,
// 1 = baked (the bake is made once, outside the timing).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>

#include "plugins/renderer_nerf/baked_field.h"
#include "plugins/renderer_nerf/build_map.h"
#include "plugins/renderer_nerf/field_renderer.h"
#include "plugins/renderer_nerf/keyframes.h"
#include "plugins/renderer_nerf/model_file.h"
#include "plugins/renderer_nerf/nerf_model.h"
#include "plugins/renderer_nerf/simd_kernels.h"
#include "plugins/renderer_nerf/synthetic_scene.h"

namespace nerfvins::nerf {
namespace {

NerfModel& RandomModel() {
  static NerfModel model = [] {
    auto o = PresetOptions("default");
    auto m = NerfModel::Create(o->model);
    m->Initialize(7);
    return std::move(*m);
  }();
  return model;
}

std::vector<float> RandomPoints(int n) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> p(3 * n);
  for (auto& v : p) v = u(rng);
  return p;
}

// Args: samples, log2 table size, coherent (1: points along 64 short rays, as
// in rendering; 0: uniform over the cube).
void BM_HashEncode(benchmark::State& state) {
  auto o = PresetOptions("default");
  o->model.grid.log2_table_size = static_cast<int>(state.range(1));
  auto model = NerfModel::Create(o->model);
  model->Initialize(7);
  const NerfModel& m = *model;
  const int n = static_cast<int>(state.range(0));
  auto p = RandomPoints(n);
  if (state.range(2)) {
    const int per_ray = n / 64;
    for (int r = 0; r < 64; ++r)
      for (int s = 0; s < per_ray; ++s) {
        float* q = &p[3 * (r * per_ray + s)];
        q[0] = 0.3f + 0.002f * r;
        q[1] = 0.4f + 0.001f * r;
        q[2] = 0.2f + 0.0017f * s;
      }
  }
  std::vector<float> out(static_cast<size_t>(n) * m.encoding_dim());
  for (auto _ : state) {
    m.grid().Encode(p.data(), n, out.data(), m.encoding_dim());
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_HashEncode)
    ->Args({2048, 14, 0})
    ->Args({2048, 16, 0})
    ->Args({2048, 19, 0})
    ->Args({2048, 14, 1})
    ->Args({2048, 16, 1})
    ->Args({2048, 19, 1});

void BM_DensityMlp(benchmark::State& state) {
  const NerfModel& m = RandomModel();
  const int n = static_cast<int>(state.range(0));
  std::vector<float> in(static_cast<size_t>(n) * m.encoding_dim(), 0.1f),
      out(static_cast<size_t>(n) * 16), scratch(m.density_mlp().ScratchSize(n));
  for (auto _ : state) {
    m.density_mlp().Forward(m.density_params(), in.data(), n, out.data(), scratch.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(SimdImplementation());
}
BENCHMARK(BM_DensityMlp)->Arg(2048);

void BM_ColorMlp(benchmark::State& state) {
  const NerfModel& m = RandomModel();
  const int n = static_cast<int>(state.range(0));
  std::vector<float> in(static_cast<size_t>(n) * m.color_in_dim(), 0.1f),
      out(static_cast<size_t>(n) * 3), scratch(m.color_mlp().ScratchSize(n));
  for (auto _ : state) {
    m.color_mlp().Forward(m.color_params(), in.data(), n, out.data(), scratch.data());
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * n);
  state.SetLabel(SimdImplementation());
}
BENCHMARK(BM_ColorMlp)->Arg(2048);

struct BenchMap {
  std::string dir;
  NerfField field;
  KeyframeSet keyframes;
};

BenchMap* LoadOrTrain() {
  static std::unique_ptr<BenchMap> map = []() -> std::unique_ptr<BenchMap> {
    auto m = std::make_unique<BenchMap>();
    if (const char* env = std::getenv("NERFVINS_BENCH_NERF_MAP"); env && *env) {
      m->dir = env;
    } else {
      m->dir = (std::filesystem::temp_directory_path() / "nerfvins_bench_nerf_map").string();
      if (!std::filesystem::exists(std::filesystem::path(m->dir) / kModelFileName)) {
        SyntheticSceneOptions so;
        so.width = 212;
        so.height = 120;
        so.frames = 120;
        if (!WriteSyntheticMap(m->dir, so).ok()) return nullptr;
        auto o = PresetOptions("demo");
        o->train.progress = true;
        auto report = BuildNerfMap(m->dir, *o, nullptr);
        if (!report.ok()) {
          std::fprintf(stderr, "training the benchmark map failed: %s\n",
                       report.status().ToString().c_str());
          return nullptr;
        }
      }
    }
    auto field = LoadField((std::filesystem::path(m->dir) / kModelFileName).string());
    auto kf = LoadKeyframes(m->dir, false);
    if (!field.ok() || !kf.ok()) {
      std::fprintf(stderr, "cannot load the benchmark map '%s': %s %s\n", m->dir.c_str(),
                   field.status().ToString().c_str(), kf.status().ToString().c_str());
      return nullptr;
    }
    m->field = std::move(*field);
    m->keyframes = std::move(*kf);
    return m;
  }();
  return map.get();
}

void BM_Render(benchmark::State& state) {
  BenchMap* map = LoadOrTrain();
  if (map == nullptr) {
    state.SkipWithError("no benchmark map");
    return;
  }
  const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
  const bool baked_mode = state.range(2) != 0;
  auto options = PresetOptions("default");
  ThreadPool pool(0);
  FieldRenderer renderer(&pool);
  // The bake is made once per process (as load_map does once per map).
  static std::unique_ptr<BakedField> baked;
  if (baked_mode && !baked) {
    auto b = BakedField::Bake(map->field, options->render.bake_subdivision,
                              options->render.bake_min_alpha, options->render.step_scale, &pool,
                              options->render.bake_max_mb);
    if (!b.ok()) {
      state.SkipWithError(b.status().ToString().c_str());
      return;
    }
    baked = std::make_unique<BakedField>(std::move(*b));
    std::fprintf(stderr, "baked %d bricks x %d^3 (%.1f MB) in %.2f s\n", baked->stats().bricks,
                 baked->stats().subdivision, baked->stats().bytes / 1048576.0,
                 baked->stats().seconds);
  }
  RenderedImage img;
  RenderTiming sum;
  int64_t frames = 0;
  size_t k = 0;
  const auto& frames_list = map->keyframes.frames;
  for (auto _ : state) {
    const Keyframe& f = frames_list[(k++ * 7) % frames_list.size()];
    const Camera cam = f.camera.Resized(w, h);
    RenderTiming t;
    const Status st =
        baked_mode ? renderer.RenderBaked(*baked, f.T_map_cam, cam, options->render, &img, &t)
                   : renderer.Render(map->field, f.T_map_cam, cam, options->render, &img, &t);
    if (!st.ok()) {
      state.SkipWithError("render failed");
      return;
    }
    sum.march_ms += t.march_ms;
    sum.encode_ms += t.encode_ms;
    sum.density_mlp_ms += t.density_mlp_ms;
    sum.color_mlp_ms += t.color_mlp_ms;
    sum.composite_ms += t.composite_ms;
    sum.lookup_ms += t.lookup_ms;
    sum.rays_hit += t.rays_hit;
    sum.density_samples += t.density_samples;
    sum.color_samples += t.color_samples;
    ++frames;
  }
  const double n = static_cast<double>(std::max<int64_t>(1, frames));
  state.counters["cpu_march_ms"] = sum.march_ms / n;
  state.counters["cpu_encode_ms"] = sum.encode_ms / n;
  state.counters["cpu_density_ms"] = sum.density_mlp_ms / n;
  state.counters["cpu_color_ms"] = sum.color_mlp_ms / n;
  state.counters["cpu_composite_ms"] = sum.composite_ms / n;
  state.counters["cpu_baked_ms"] = sum.lookup_ms / n;
  state.counters["density_spr"] = double(sum.density_samples) / std::max<int64_t>(1, sum.rays_hit);
  state.counters["color_spr"] = double(sum.color_samples) / std::max<int64_t>(1, sum.rays_hit);
  state.counters["threads"] = pool.num_threads();
  state.SetLabel(SimdImplementation());
}
BENCHMARK(BM_Render)
    ->ArgNames({"w", "h", "baked"})
    ->Args({212, 120, 0})
    ->Args({424, 240, 0})
    ->Args({212, 120, 1})
    ->Args({424, 240, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Repetitions(5)
    ->ReportAggregatesOnly(true)
    ->ComputeStatistics("min", [](const std::vector<double>& v) {
      return *std::min_element(v.begin(), v.end());
    });

}  // namespace
}  // namespace nerfvins::nerf

BENCHMARK_MAIN();
