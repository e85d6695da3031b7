#include "plugins/renderer_nerf/trainer.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "plugins/renderer_nerf/cpu_timer.h"
#include "plugins/renderer_nerf/image_metrics.h"
#include "plugins/renderer_nerf/volume_render.h"

namespace nerfvins::nerf {

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// SplitMix64: decorrelated seeds for (seed, iteration, chunk).
uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
uint64_t SeedFor(uint64_t seed, uint64_t a, uint64_t b) {
  return Mix(Mix(Mix(seed) ^ a) ^ (b * 0x632BE59BD9B4E019ull));
}

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const int t = static_cast<int>(s + 0.5);
  if (t >= 3600)
    std::snprintf(buf, sizeof(buf), "%dh%02dm", t / 3600, (t / 60) % 60);
  else
    std::snprintf(buf, sizeof(buf), "%dm%02ds", t / 60, t % 60);
  return buf;
}

inline float Huber(float x, float delta, float* d) {
  const float a = std::abs(x);
  if (a <= delta) {
    *d = x;
    return 0.5f * x * x;
  }
  *d = x > 0 ? delta : -delta;
  return delta * (a - 0.5f * delta);
}

inline float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

}  // namespace

// ---------------------------------------------------------------------------
// Scene space
// ---------------------------------------------------------------------------

Result<SceneSpace> MakeSceneSpace(const SceneOptions& o, const KeyframeSet& kf,
                                  const std::vector<int>& frames) {
  if (frames.empty()) return InvalidArgumentError("no training keyframes");
  if (o.space == "ndc") {
    Vec3 mean_p = Vec3::Zero(), mean_z = Vec3::Zero(), mean_y = Vec3::Zero();
    double ax = 0, ay = 0;
    for (int i : frames) {
      const SE3d& T = kf.frames[i].T_map_cam;
      mean_p += T.p();
      mean_z += T.R().col(2);
      mean_y += T.R().col(1);
      const Camera& c = kf.frames[i].camera;
      ax += c.fx() / (0.5 * c.width());
      ay += c.fy() / (0.5 * c.height());
    }
    const double n = static_cast<double>(frames.size());
    mean_p /= n;
    ax /= n * o.ndc_fov_scale;
    ay /= n * o.ndc_fov_scale;
    if (mean_z.norm() < 1e-6)
      return InvalidArgumentError("scene.space ndc: the keyframes do not face one direction");
    const Vec3 z = mean_z.normalized();
    const Vec3 x = mean_y.cross(z);
    if (x.norm() < 1e-6)
      return InvalidArgumentError("scene.space ndc: degenerate mean camera orientation");
    Mat3 R;
    R.col(0) = x.normalized();
    R.col(2) = z;
    R.col(1) = z.cross(R.col(0));
    return SceneSpace::Ndc(SE3d(R, mean_p), o.ndc_near, ax, ay);
  }
  if (!o.bounds_min.empty())
    return SceneSpace::Aabb(Vec3(o.bounds_min[0], o.bounds_min[1], o.bounds_min[2]),
                            Vec3(o.bounds_max[0], o.bounds_max[1], o.bounds_max[2]));
  if (kf.has_scene_bounds) return SceneSpace::Aabb(kf.scene_bounds_min, kf.scene_bounds_max);
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const auto& f : kf.frames) {
    lo = lo.cwiseMin(f.T_map_cam.p());
    hi = hi.cwiseMax(f.T_map_cam.p());
  }
  lo -= Vec3::Constant(o.margin);
  hi += Vec3::Constant(o.margin);
  // A degenerate axis (all cameras in a plane, no margin) still needs a size.
  for (int a = 0; a < 3; ++a)
    if (hi[a] - lo[a] < 1e-3) {
      lo[a] -= 0.5;
      hi[a] += 0.5;
    }
  return SceneSpace::Aabb(lo, hi);
}

// ---------------------------------------------------------------------------
// Evaluation
// ---------------------------------------------------------------------------

Result<EvalResult> EvaluateField(const NerfField& field, const KeyframeSet& kf,
                                 const std::vector<int>& frames, const RenderOptions& options,
                                 ThreadPool* pool, const std::string& output_dir) {
  EvalResult r;
  if (frames.empty()) return r;
  FieldRenderer renderer(pool);
  RenderedImage img;
  if (!output_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(output_dir, ec);
    if (ec)
      return InternalError("cannot create eval_output_dir '" + output_dir + "': " + ec.message());
  }
  for (int i : frames) {
    const Keyframe& f = kf.frames[i];
    if (f.rgb.empty())
      return FailedPreconditionError("EvaluateField: keyframe images are not loaded");
    RenderTiming timing;
    NV_RETURN_IF_ERROR(renderer.Render(field, f.T_map_cam, f.camera, options, &img, &timing));
    cv::Mat pred(img.height, img.width, CV_32FC3, img.rgb.data());
    cv::Mat gt;
    f.rgb.convertTo(gt, CV_32FC3, 1.0 / 255.0);
    r.psnr += Psnr(pred, gt);
    r.ssim += Ssim(pred, gt);
    r.mean_render_ms += timing.wall_ms;
    ++r.frames;
    if (!output_dir.empty()) {
      cv::Mat out8, both;
      pred.convertTo(out8, CV_8UC3, 255.0);
      cv::hconcat(out8, f.rgb, both);
      cv::cvtColor(both, both, cv::COLOR_RGB2BGR);
      char name[64];
      std::snprintf(name, sizeof(name), "heldout_%06d.png", f.index);
      cv::imwrite((std::filesystem::path(output_dir) / name).string(), both);
    }
  }
  r.psnr /= r.frames;
  r.ssim /= r.frames;
  r.mean_render_ms /= r.frames;
  return r;
}

// ---------------------------------------------------------------------------
// Trainer
// ---------------------------------------------------------------------------

struct Trainer::Chunk {
  // Kept until the hash-table gradient pass of the iteration.
  std::vector<float> pos;    // 3 x m, kept samples (model space)
  std::vector<float> d_enc;  // E x m
  int m = 0;
  std::vector<float> d_mlp;  // MLP parameter gradient of this chunk
  double loss = 0, sq_err = 0;
  int rays = 0;
  int64_t marched = 0;
};

struct Trainer::Worker {
  std::vector<float> ts, dts, sigma, logit_ok, target, enc, hidden, dens, cin, cact, logits, rgb,
      d_rgb, d_sigma, d_logits, d_cin, d_dens, scratch;
  std::vector<int> ray_first, ray_frame;
  std::vector<float> ray_sh;
  EvalBuffers eval;
  TrainTiming timing;
};

std::string TrainTiming::ToString(int it) const {
  const double n = std::max(1, it);
  char s[512];
  std::snprintf(
      s, sizeof(s),
      "cpu ms/iteration: march %.1f, encode %.1f, density fwd %.1f, colour fwd %.1f, composite "
      "%.1f, "
      "colour bwd %.1f, density bwd %.1f, grid bwd %.1f, adam %.1f, occupancy %.1f (total %.1f)",
      march / n, encode / n, density_fwd / n, color_fwd / n, composite / n, color_bwd / n,
      density_bwd / n, grid_bwd / n, adam / n, occupancy / n, Total() / n);
  return s;
}

Trainer::~Trainer() = default;

Result<std::unique_ptr<Trainer>> Trainer::Create(const NerfOptions& options,
                                                 const KeyframeSet* keyframes) {
  NV_RETURN_IF_ERROR(options.Validate());
  if (keyframes == nullptr || keyframes->frames.empty())
    return InvalidArgumentError("no keyframes to train on");
  std::unique_ptr<Trainer> t(new Trainer());
  t->options_ = options;
  t->keyframes_ = keyframes;
  NV_RETURN_IF_ERROR(t->Init());
  return t;
}

Status Trainer::Init() {
  const auto& frames = keyframes_->frames;
  const int n = static_cast<int>(frames.size());
  const int every = options_.train.holdout_every;
  for (int i = 0; i < n; ++i) {
    if (frames[i].rgb.empty())
      return FailedPreconditionError("keyframe " + std::to_string(i) + " has no image");
    // Frames 0, every, 2 every, ... are held out (the LLFF / NeRF convention).
    if (every >= 2 && n >= 2 && i % every == 0)
      heldout_frames_.push_back(i);
    else
      train_frames_.push_back(i);
  }
  if (train_frames_.empty())
    return InvalidArgumentError("train.holdout_every leaves no training keyframes");

  // One bearing table per distinct camera.
  frame_bearing_.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    for (size_t b = 0; b < bearings_.size(); ++b)
      if (bearings_[b].Matches(frames[i].camera)) frame_bearing_[i] = static_cast<int>(b);
    if (frame_bearing_[i] < 0) {
      bearings_.push_back(ComputeBearings(frames[i].camera));
      frame_bearing_[i] = static_cast<int>(bearings_.size()) - 1;
    }
  }

  NV_ASSIGN_OR_RETURN(field_.space, MakeSceneSpace(options_.scene, *keyframes_, train_frames_));
  NV_ASSIGN_OR_RETURN(field_.model, NerfModel::Create(options_.model));
  field_.model.Initialize(static_cast<uint64_t>(options_.train.seed));
  field_.march = options_.march;
  field_.occupancy = OccupancyGrid(options_.occupancy.resolution, 0.0f);
  pool_ = std::make_unique<ThreadPool>(options_.threads);
  for (int i = 0; i < pool_->num_threads(); ++i) workers_.push_back(std::make_unique<Worker>());
  ComputeVisibility();

  field_.model.grid().InitGradient(&grid_grad_);
  grid_m_.assign(field_.model.grid().num_params(), 0.0f);
  grid_v_.assign(field_.model.grid().num_params(), 0.0f);
  mlp_m_.assign(field_.model.mlp_params().size(), 0.0f);
  mlp_v_.assign(field_.model.mlp_params().size(), 0.0f);
  mlp_grad_.assign(field_.model.mlp_params().size(), 0.0f);
  stats_.samples_per_ray = options_.march.max_samples_per_ray;
  return Status::Ok();
}

void Trainer::ComputeVisibility() {
  // A cell is visible if its centre projects into a training keyframe (up to
  // 128 evenly spread ones) in front of the camera, with a margin of 10 % of
  // the image size. Projection ignores distortion (the margin covers it).
  OccupancyGrid& g = field_.occupancy;
  const int R = g.resolution();
  std::vector<int> cams;
  const int step = std::max<int>(1, static_cast<int>(train_frames_.size()) / 128);
  for (size_t i = 0; i < train_frames_.size(); i += step) cams.push_back(train_frames_[i]);
  struct Cam {
    Mat3 R_cam_map;
    Vec3 p_map_cam;
    double fx, fy, cx, cy, w, h;
  };
  std::vector<Cam> cs;
  for (int i : cams) {
    const Keyframe& f = keyframes_->frames[i];
    cs.push_back({f.T_map_cam.R().transpose(), f.T_map_cam.p(), f.camera.fx(), f.camera.fy(),
                  f.camera.cx(), f.camera.cy(), double(f.camera.width()),
                  double(f.camera.height())});
  }
  std::vector<uint8_t>& vis = g.visible();
  pool_->ParallelFor(R, [&](int z, int) {
    for (int y = 0; y < R; ++y)
      for (int x = 0; x < R; ++x) {
        const Vec3 pm((x + 0.5) / R, (y + 0.5) / R, (z + 0.5) / R);
        const Vec3 p = field_.space.ModelToMap(pm);
        uint8_t seen = 0;
        for (const Cam& c : cs) {
          const Vec3 q = c.R_cam_map * (p - c.p_map_cam);
          if (q.z() <= 1e-6) continue;
          const double u = c.fx * q.x() / q.z() + c.cx, v = c.fy * q.y() / q.z() + c.cy;
          if (u > -0.1 * c.w && u < 1.1 * c.w && v > -0.1 * c.h && v < 1.1 * c.h) {
            seen = 1;
            break;
          }
        }
        vis[g.CellIndex(x, y, z)] = seen;
      }
  });
  // Start with every visible cell occupied.
  for (size_t i = 0; i < vis.size(); ++i) g.density()[i] = vis[i] ? 1e30f : 0.0f;
  g.Rebuild(0.0f);
  for (float& d : g.density()) d = 0.0f;
}

double Trainer::Progress() const {
  const TrainOptions& t = options_.train;
  double f = static_cast<double>(iteration_) / t.iterations;
  if (t.max_seconds > 0 && run_start_valid_) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - run_start_).count();
    f = std::max(f, elapsed / t.max_seconds);
  }
  return std::min(1.0, f);
}

double Trainer::StepFactor(double progress) const {
  const TrainOptions& t = options_.train;
  if (t.coarse_step_factor <= 1.0 || progress >= t.coarse_step_fraction) return 1.0;
  return std::pow(t.coarse_step_factor, 1.0 - progress / t.coarse_step_fraction);
}

double Trainer::LearningRate(double progress) const {
  const TrainOptions& t = options_.train;
  if (progress <= t.lr_decay_start || t.lr_decay_start >= 1.0) return t.learning_rate;
  const double f = std::min(1.0, (progress - t.lr_decay_start) / (1.0 - t.lr_decay_start));
  return t.learning_rate * std::pow(t.lr_final_factor, f);
}

void Trainer::ProcessChunk(int c, int n_rays, Worker* w) {
  Chunk& ch = *chunks_[c];
  const TrainOptions& to = options_.train;
  const NerfModel& model = field_.model;
  const int E = model.encoding_dim(), D = model.density_out_dim(), C = model.color_in_dim();
  const int H = options_.model.hidden_width;
  const int r0 = c * to.chunk_rays;
  const int r1 = std::min(n_rays, r0 + to.chunk_rays);
  const int nr = r1 - r0;
  MarchParams mp = field_.march_params();
  mp.step_factor = static_cast<float>(step_factor_);
  TrainTiming& tm = w->timing;
  double tc = ThreadCpuMs();
  auto lap = [&](double* acc) {
    const double now = ThreadCpuMs();
    *acc += now - tc;
    tc = now;
  };
  const int max_spr = options_.march.max_samples_per_ray;
  const float bg[3] = {float(options_.render.background[0]), float(options_.render.background[1]),
                       float(options_.render.background[2])};
  const float min_T = static_cast<float>(to.min_transmittance);
  const float huber_delta = static_cast<float>(to.huber_delta);
  const float logit_max = static_cast<float>(options_.model.density_logit_max);
  std::mt19937_64 rng(
      SeedFor(static_cast<uint64_t>(to.seed), static_cast<uint64_t>(iteration_), c));
  std::uniform_int_distribution<int> pick_frame(0, static_cast<int>(train_frames_.size()) - 1);
  std::uniform_real_distribution<float> uni(0.0f, 1.0f);

  ch.d_mlp.assign(model.mlp_params().size(), 0.0f);
  ch.loss = ch.sq_err = 0;
  ch.rays = 0;
  ch.marched = 0;
  ch.m = 0;

  // 1. Rays and samples.
  w->ray_first.assign(1, 0);
  w->target.clear();
  w->ray_sh.clear();
  w->ts.clear();
  w->dts.clear();
  ch.pos.clear();
  std::vector<float> ts_buf(max_spr), dts_buf(max_spr);
  for (int k = 0; k < nr; ++k) {
    const Keyframe* f = nullptr;
    const float* b = nullptr;
    int u = 0, v = 0;
    for (int tries = 0; tries < 16; ++tries) {
      f = &keyframes_->frames[train_frames_[pick_frame(rng)]];
      const BearingTable& bt = bearings_[frame_bearing_[f->index]];
      u = std::uniform_int_distribution<int>(0, f->camera.width() - 1)(rng);
      v = std::uniform_int_distribution<int>(0, f->camera.height() - 1)(rng);
      b = bt.xyz.data() + 3 * (static_cast<size_t>(v) * f->camera.width() + u);
      if (std::isfinite(b[0])) break;
      b = nullptr;
    }
    const float jitter = uni(rng);
    if (b == nullptr) continue;
    const Mat3 R = f->T_map_cam.R();
    const Vec3 d = R * Vec3(b[0], b[1], b[2]);
    ModelRay ray;
    if (!field_.space.ToModelRay(f->T_map_cam.p(), d, R.col(2), &ray)) continue;
    float t = ray.t_near + jitter * mp.StepAt(ray.t_near);
    const int m = MarchRay(field_.occupancy, ray.o, ray.d, &t, ray.t_far, mp, max_spr,
                           ts_buf.data(), dts_buf.data());
    const uint8_t* px = f->rgb.ptr<uint8_t>(v) + 3 * u;
    for (int q = 0; q < 3; ++q) w->target.push_back(px[q] / 255.0f);
    float sh[kShCoefficients];
    SphericalHarmonics16(float(d.x()), float(d.y()), float(d.z()), sh);
    w->ray_sh.insert(w->ray_sh.end(), sh, sh + kShCoefficients);
    for (int s = 0; s < m; ++s) {
      const float ts = ts_buf[s];
      ch.pos.push_back(ray.o.x() + ts * ray.d.x());
      ch.pos.push_back(ray.o.y() + ts * ray.d.y());
      ch.pos.push_back(ray.o.z() + ts * ray.d.z());
      w->dts.push_back(dts_buf[s]);
      w->ts.push_back(ts);
    }
    w->ray_first.push_back(w->ray_first.back() + m);
  }
  const int rays = static_cast<int>(w->ray_first.size()) - 1;
  const int n = w->ray_first.back();
  ch.rays = rays;
  ch.marched = n;
  lap(&tm.march);
  if (rays == 0) return;

  // 2. Density of every sample.
  auto grow = [](std::vector<float>& v, size_t s) {
    if (v.size() < s) v.resize(s);
  };
  grow(w->enc, size_t(E) * n);
  grow(w->hidden, size_t(H) * n);
  grow(w->dens, size_t(D) * n);
  grow(w->sigma, n);
  grow(w->scratch, model.density_mlp().ScratchSize(n));
  model.grid().Encode(ch.pos.data(), n, w->enc.data(), E);
  lap(&tm.encode);
  model.density_mlp().ForwardTrain(model.density_params(), w->enc.data(), n, w->hidden.data(),
                                   w->dens.data());
  for (int s = 0; s < n; ++s) w->sigma[s] = model.Sigma(w->dens[size_t(s) * D]);
  lap(&tm.density_fwd);

  // 3. Keep the samples up to termination (compacting in place).
  std::vector<int> kept_first(rays + 1, 0);
  int m = 0;
  for (int r = 0; r < rays; ++r) {
    kept_first[r] = m;
    float T = 1.0f;
    for (int s = w->ray_first[r]; s < w->ray_first[r + 1]; ++s) {
      if (s != m) {
        std::copy_n(&ch.pos[3 * size_t(s)], 3, &ch.pos[3 * size_t(m)]);
        std::copy_n(&w->enc[size_t(E) * s], E, &w->enc[size_t(E) * m]);
        std::copy_n(&w->hidden[size_t(H) * s], H, &w->hidden[size_t(H) * m]);
        std::copy_n(&w->dens[size_t(D) * s], D, &w->dens[size_t(D) * m]);
        w->sigma[m] = w->sigma[s];
        w->dts[m] = w->dts[s];
        w->ts[m] = w->ts[s];
      }
      ++m;
      T *= std::exp(-w->sigma[s] * w->dts[s]);
      if (T < min_T) break;
    }
  }
  kept_first[rays] = m;
  ch.m = m;

  // 4. Colour of the kept samples.
  grow(w->cin, size_t(C) * m);
  grow(w->cact, model.color_mlp().ActivationsSize(m));
  grow(w->logits, size_t(3) * m);
  grow(w->rgb, size_t(3) * m);
  grow(w->d_rgb, size_t(3) * m);
  grow(w->d_sigma, m);
  grow(w->d_logits, size_t(3) * m);
  grow(w->d_cin, size_t(C) * m);
  grow(w->d_dens, size_t(D) * m);
  grow(w->scratch, std::max(model.color_mlp().ScratchSize(m), model.density_mlp().ScratchSize(m)));
  for (int r = 0; r < rays; ++r)
    for (int s = kept_first[r]; s < kept_first[r + 1]; ++s) {
      float* dst = &w->cin[size_t(C) * s];
      std::copy_n(&w->dens[size_t(D) * s], D, dst);
      std::copy_n(&w->ray_sh[size_t(kShCoefficients) * r], kShCoefficients, dst + D);
    }
  model.color_mlp().ForwardTrain(model.color_params(), w->cin.data(), m, w->cact.data(),
                                 w->logits.data());
  for (int i = 0; i < 3 * m; ++i) w->rgb[i] = Sigmoid(w->logits[i]);
  lap(&tm.color_fwd);

  // 5. Composite, loss, backward through the compositing.
  const float inv = 1.0f / (3.0f * static_cast<float>(n_rays));
  // The distortion loss ramps up over twice the occupancy warm-up: at the start
  // every ray is fog and the loss would drive the field transparent.
  const double ramp =
      std::min(1.0, (iteration_ + 1.0) / std::max(1.0, 2.0 * options_.occupancy.warmup_iterations));
  const float dist_scale =
      static_cast<float>(to.distortion_weight * ramp) / static_cast<float>(n_rays);
  for (int r = 0; r < rays; ++r) {
    const int s0 = kept_first[r], ns = kept_first[r + 1] - s0;
    const CompositeResult cr =
        CompositeRay(&w->sigma[s0], &w->rgb[3 * size_t(s0)], &w->dts[s0], nullptr, ns, bg, min_T);
    float d_color[3];
    for (int q = 0; q < 3; ++q) {
      const float diff = cr.rgb[q] - w->target[3 * size_t(r) + q];
      float dh;
      ch.loss += Huber(diff, huber_delta, &dh) * inv;
      ch.sq_err += double(diff) * diff;
      d_color[q] = dh * inv;
    }
    CompositeRayBackward(&w->sigma[s0], &w->rgb[3 * size_t(s0)], &w->dts[s0], ns, cr, bg, d_color,
                         &w->d_sigma[s0], &w->d_rgb[3 * size_t(s0)]);
    if (dist_scale > 0.0f)
      ch.loss += dist_scale * DistortionLoss(&w->sigma[s0], &w->ts[s0], &w->dts[s0], cr.used,
                                             dist_scale, &w->d_sigma[s0]);
  }
  for (int i = 0; i < 3 * m; ++i) w->d_logits[i] = w->d_rgb[i] * w->rgb[i] * (1.0f - w->rgb[i]);
  lap(&tm.composite);

  // 6. Backward through the networks.
  float* d_color_params = ch.d_mlp.data() + model.color_params_offset();
  model.color_mlp().Backward(model.color_params(), w->cin.data(), w->cact.data(),
                             w->d_logits.data(), m, d_color_params, w->d_cin.data(),
                             w->scratch.data());
  lap(&tm.color_bwd);
  for (int s = 0; s < m; ++s) {
    float* dd = &w->d_dens[size_t(D) * s];
    std::copy_n(&w->d_cin[size_t(C) * s], D, dd);
    const float logit = w->dens[size_t(D) * s];
    if (logit < logit_max) dd[0] += w->d_sigma[s] * w->sigma[s];
  }
  grow(ch.d_enc, size_t(E) * m);
  ch.pos.resize(3 * size_t(m));
  model.density_mlp().Backward(model.density_params(), w->enc.data(), w->hidden.data(),
                               w->d_dens.data(), m, ch.d_mlp.data(), ch.d_enc.data(),
                               w->scratch.data());
  lap(&tm.density_bwd);
}

Status Trainer::Step() {
  const TrainOptions& to = options_.train;
  const NerfModel& model = field_.model;
  // Schedules follow the progress: iterations done, or time used under a cap.
  const double progress = Progress();
  step_factor_ = StepFactor(progress);
  // Rays for the target number of samples (from the running samples per ray).
  const double spr = std::max(1.0, stats_.samples_per_ray);
  int n_rays = static_cast<int>(to.batch_samples / spr);
  n_rays = std::min(to.max_batch_rays, std::max(to.min_batch_rays, n_rays));
  const int n_chunks = (n_rays + to.chunk_rays - 1) / to.chunk_rays;
  while (static_cast<int>(chunks_.size()) < n_chunks) chunks_.push_back(std::make_unique<Chunk>());

  pool_->ParallelFor(n_chunks,
                     [&](int c, int worker) { ProcessChunk(c, n_rays, workers_[worker].get()); });

  double loss = 0, sq = 0;
  int64_t rays = 0, marched = 0, kept = 0;
  for (int c = 0; c < n_chunks; ++c) {
    loss += chunks_[c]->loss;
    sq += chunks_[c]->sq_err;
    rays += chunks_[c]->rays;
    marched += chunks_[c]->marched;
    kept += chunks_[c]->m;
  }

  // Hash-table gradients, one level per task, samples in chunk order.
  HashGrid& grid = field_.model.grid();
  const int E = model.encoding_dim();
  pool_->ParallelFor(grid.num_levels(), [&](int l, int worker) {
    const double t0 = ThreadCpuMs();
    for (int c = 0; c < n_chunks; ++c) {
      const Chunk& ch = *chunks_[c];
      if (ch.m > 0)
        grid.AccumulateGradientLevel(l, ch.pos.data(), ch.d_enc.data(), ch.m, E, &grid_grad_);
    }
    workers_[worker]->timing.grid_bwd += ThreadCpuMs() - t0;
  });

  ++adam_step_;
  const double lr = LearningRate(progress);
  const float b1 = float(to.adam_beta1), b2 = float(to.adam_beta2), eps = float(to.adam_eps);
  const float bc1 = float(1.0 - std::pow(to.adam_beta1, adam_step_));
  const float bc2 = float(1.0 - std::pow(to.adam_beta2, adam_step_));
  const float step = float(lr) / bc1;
  const float inv_sqrt_bc2 = 1.0f / std::sqrt(bc2);

  // MLP: reduce chunk gradients in chunk order, weight decay, Adam.
  std::vector<float>& mlp = field_.model.mlp_params();
  const int P = static_cast<int>(mlp.size());
  const int block = 1024;
  const float wd = float(to.weight_decay);
  pool_->ParallelFor((P + block - 1) / block, [&](int b, int worker) {
    const double t0 = ThreadCpuMs();
    const int i0 = b * block, i1 = std::min(P, i0 + block);
    for (int i = i0; i < i1; ++i) {
      float g = 0.0f;
      for (int c = 0; c < n_chunks; ++c) g += chunks_[c]->d_mlp[i];
      g += wd * mlp[i];
      mlp_m_[i] = b1 * mlp_m_[i] + (1.0f - b1) * g;
      mlp_v_[i] = b2 * mlp_v_[i] + (1.0f - b2) * g * g;
      mlp[i] -= step * mlp_m_[i] / (std::sqrt(mlp_v_[i]) * inv_sqrt_bc2 + eps);
    }
    workers_[worker]->timing.adam += ThreadCpuMs() - t0;
  });

  // Hash tables: lazy Adam over the touched rows.
  const int F = grid.features_per_level();
  pool_->ParallelFor(grid.num_levels(), [&](int l, int worker) {
    const double t0 = ThreadCpuMs();
    const HashGridLevel& lv = grid.level(l);
    float* p = grid.params().data();
    auto update_row = [&](size_t r) {
      for (int f = 0; f < F; ++f) {
        const size_t i = r * F + f;
        const float g = grid_grad_.grad[i];
        grid_m_[i] = b1 * grid_m_[i] + (1.0f - b1) * g;
        grid_v_[i] = b2 * grid_v_[i] + (1.0f - b2) * g * g;
        p[i] -= step * grid_m_[i] / (std::sqrt(grid_v_[i]) * inv_sqrt_bc2 + eps);
        grid_grad_.grad[i] = 0.0f;
      }
      grid_grad_.touched_flag[r] = 0;
    };
    // The rows are independent, so their order does not change the result.
    // When many rows of the level were touched, walking the flags in address
    // order (sequential, prefetch-friendly) beats the random order of the list.
    if (grid_grad_.touched[l].size() * 16 > lv.size) {
      uint8_t* flag = grid_grad_.touched_flag.data() + lv.offset;
      for (uint32_t row = 0; row < lv.size; ++row)
        if (flag[row]) update_row(lv.offset + row);
    } else {
      for (uint32_t row : grid_grad_.touched[l]) update_row(lv.offset + row);
    }
    grid_grad_.touched[l].clear();
    workers_[worker]->timing.adam += ThreadCpuMs() - t0;
  });

  stats_.iteration = iteration_ + 1;
  stats_.loss = loss;
  stats_.rays = static_cast<int>(rays);
  stats_.psnr = rays > 0 && sq > 0 ? -10.0 * std::log10(sq / (3.0 * rays)) : 0.0;
  if (rays > 0) {
    const double a = iteration_ == 0 ? 1.0 : 0.1;
    stats_.samples_per_ray = (1 - a) * stats_.samples_per_ray + a * double(marched) / rays;
    stats_.kept_per_ray = (1 - a) * stats_.kept_per_ray + a * double(kept) / rays;
  }
  stats_.learning_rate = lr;
  stats_.step_factor = step_factor_;

  if ((iteration_ + 1) % options_.occupancy.update_interval == 0 &&
      iteration_ + 1 >= options_.occupancy.warmup_iterations) {
    const double t0 = ThreadCpuMs();
    UpdateOccupancy(iteration_);
    workers_[0]->timing.occupancy += ThreadCpuMs() - t0;  // main thread only (lower bound)
  }
  stats_.occupied_fraction = field_.occupancy.occupied_fraction();
  TrainTiming sum;
  for (const auto& wk : workers_) {
    const TrainTiming& t = wk->timing;
    sum.march += t.march;
    sum.encode += t.encode;
    sum.density_fwd += t.density_fwd;
    sum.color_fwd += t.color_fwd;
    sum.composite += t.composite;
    sum.color_bwd += t.color_bwd;
    sum.density_bwd += t.density_bwd;
    sum.grid_bwd += t.grid_bwd;
    sum.adam += t.adam;
    sum.occupancy += t.occupancy;
  }
  stats_.timing = sum;
  ++iteration_;
  return Status::Ok();
}

void Trainer::UpdateOccupancy(int it) {
  OccupancyGrid& g = field_.occupancy;
  const OccupancyOptions& o = options_.occupancy;
  const int R = g.resolution();
  const int N = g.num_cells();
  std::vector<float>& dens = g.density();
  const float decay = float(o.decay);
  for (float& d : dens) d *= decay;

  std::vector<int> cells;
  // The first update after the warm-up (no pruning until then) sees every cell.
  const bool warm = it + 1 < o.warmup_iterations + o.update_interval;
  const uint64_t thr = static_cast<uint64_t>(o.update_fraction * 18446744073709551615.0);
  const uint64_t salt = SeedFor(uint64_t(options_.train.seed), uint64_t(it), 0x0CCu);
  for (int i = 0; i < N; ++i) {
    if (!g.visible()[i]) continue;
    if (warm || g.Occupied(i) || Mix(salt ^ uint64_t(i)) <= thr) cells.push_back(i);
  }
  const int per_task = 4096;
  const int tasks = (static_cast<int>(cells.size()) + per_task - 1) / per_task;
  pool_->ParallelFor(tasks, [&](int task, int worker) {
    const int c0 = task * per_task, c1 = std::min<int>(cells.size(), c0 + per_task);
    std::mt19937_64 rng(SeedFor(uint64_t(options_.train.seed) ^ 0x5EEDu, uint64_t(it), task));
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<float> xyz(3 * size_t(c1 - c0)), sigma(c1 - c0);
    for (int k = c0; k < c1; ++k) {
      int x, y, z;
      g.CellCoords(cells[k], &x, &y, &z);
      xyz[3 * (k - c0) + 0] = (x + u(rng)) / R;
      xyz[3 * (k - c0) + 1] = (y + u(rng)) / R;
      xyz[3 * (k - c0) + 2] = (z + u(rng)) / R;
    }
    EvalDensity(field_.model, xyz.data(), c1 - c0, sigma.data(), &workers_[worker]->eval);
    for (int k = c0; k < c1; ++k) dens[cells[k]] = std::max(dens[cells[k]], sigma[k - c0]);
  });
  // The mean cap (Mueller et al.) keeps a grid whose densities are all still
  // low from going empty; it only applies at the first update. Later the
  // mean is dominated by decayed estimates of cells not re-evaluated, and
  // capping by it would let the occupied set creep back into free space.
  const double sigma_thr = -std::log(1.0 - o.threshold) / field_.march_params().dt_min;
  g.Rebuild(static_cast<float>(warm ? std::min(sigma_thr, g.MeanDensity()) : sigma_thr));
}

void Trainer::RefreshOccupancy() {
  OccupancyGrid& g = field_.occupancy;
  const OccupancyOptions& o = options_.occupancy;
  if (o.final_samples_per_cell <= 0) return;
  const int R = g.resolution();
  const int N = g.num_cells();
  const int S = o.final_samples_per_cell;
  std::vector<float>& dens = g.density();
  const int per_task = 2048;
  const int tasks = (N + per_task - 1) / per_task;
  pool_->ParallelFor(tasks, [&](int task, int worker) {
    const int c0 = task * per_task, c1 = std::min(N, c0 + per_task);
    std::mt19937_64 rng(SeedFor(uint64_t(options_.train.seed) ^ 0xF1A1u, 0, task));
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<int> cells;
    for (int i = c0; i < c1; ++i)
      if (g.visible()[i]) cells.push_back(i);
    std::vector<float> xyz(3 * cells.size() * S), sigma(cells.size() * S);
    for (size_t k = 0; k < cells.size(); ++k) {
      int x, y, z;
      g.CellCoords(cells[k], &x, &y, &z);
      for (int s = 0; s < S; ++s) {
        float* p = &xyz[3 * (k * S + s)];
        p[0] = (x + u(rng)) / R;
        p[1] = (y + u(rng)) / R;
        p[2] = (z + u(rng)) / R;
      }
    }
    EvalDensity(field_.model, xyz.data(), static_cast<int>(sigma.size()), sigma.data(),
                &workers_[worker]->eval);
    for (size_t k = 0; k < cells.size(); ++k) {
      float mx = 0.0f;
      for (int s = 0; s < S; ++s) mx = std::max(mx, sigma[k * S + s]);
      dens[cells[k]] = mx;
    }
  });
  // Capped by the mean density over the visible cells (as the first update):
  // a field trained too briefly to rise above the threshold anywhere keeps its
  // densest cells instead of becoming empty. A trained field's mean is far
  // above the threshold (surfaces are dense), so the cap does not apply there.
  const double sigma_thr = -std::log(1.0 - o.threshold) / field_.march_params().dt_min;
  g.Rebuild(static_cast<float>(std::min(sigma_thr, g.MeanDensity())));
}

Status Trainer::Run(const ProgressFn& progress) {
  const TrainOptions& to = options_.train;
  const auto t0 = Clock::now();
  run_start_ = t0;
  run_start_valid_ = true;
  const bool tty = isatty(STDERR_FILENO);
  auto last_print = t0;
  double last_fraction_printed = -1.0;
  Status status = Status::Ok();
  while (iteration_ < to.iterations) {
    NV_RETURN_IF_ERROR(Step());
    const auto now = Clock::now();
    const double elapsed = Seconds(t0, now);
    const double it_rate = iteration_ / std::max(elapsed, 1e-9);
    double remaining = (to.iterations - iteration_) / it_rate;
    if (to.max_seconds > 0) remaining = std::min(remaining, to.max_seconds - elapsed);
    const double fraction =
        to.max_seconds > 0 ? std::max(double(iteration_) / to.iterations, elapsed / to.max_seconds)
                           : double(iteration_) / to.iterations;
    const bool last =
        iteration_ >= to.iterations || (to.max_seconds > 0 && elapsed >= to.max_seconds);
    if (Seconds(last_print, now) >= (tty ? 0.5 : 30.0) || last || iteration_ == 1 ||
        (!tty && fraction - last_fraction_printed >= 0.1)) {
      last_print = now;
      last_fraction_printed = fraction;
      char msg[256];
      std::snprintf(msg, sizeof(msg),
                    "iter %d/%d | loss %.5f | psnr %.2f dB | %.1f it/s | %d rays x %.1f (%.1f "
                    "kept) samples | "
                    "occ %.1f%% | step x%.2f | lr %.2g | ETA %s",
                    iteration_, to.iterations, stats_.loss, stats_.psnr, it_rate, stats_.rays,
                    stats_.samples_per_ray, stats_.kept_per_ray, 100.0 * stats_.occupied_fraction,
                    stats_.step_factor, stats_.learning_rate, FormatDuration(remaining).c_str());
      if (to.progress) {
        const int bar = 24, filled = static_cast<int>(fraction * bar);
        std::string b(filled, '#');
        b.resize(bar, '.');
        std::fprintf(stderr, tty ? "\r[nerf] [%s] %s\033[K" : "[nerf] [%s] %s\n", b.c_str(), msg);
        std::fflush(stderr);
      }
      if (progress && !progress(0.95 * fraction, msg)) {
        status = Status(StatusCode::kCancelled,
                        "training cancelled at iteration " + std::to_string(iteration_));
        break;
      }
    }
    if (to.max_seconds > 0 && elapsed >= to.max_seconds && iteration_ < to.iterations) {
      stopped_by_time_ = true;
      break;
    }
  }
  if (to.progress && tty) std::fprintf(stderr, "\n");
  if (to.progress) std::fprintf(stderr, "[nerf] %s\n", stats_.timing.ToString(iteration_).c_str());
  train_seconds_ = Seconds(t0, Clock::now());
  if (!status.ok()) return status;
  RefreshOccupancy();
  return Status::Ok();
}

}  // namespace nerfvins::nerf
