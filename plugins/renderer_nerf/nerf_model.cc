#include "plugins/renderer_nerf/nerf_model.h"

#include <Eigen/Core>

namespace nerfvins::nerf {

Result<NerfModel> NerfModel::Create(const ModelOptions& options) {
  NerfModel m;
  m.options_ = options;
  NV_ASSIGN_OR_RETURN(m.grid_, HashGrid::Create(options.grid));
  m.density_mlp_ = Mlp(m.grid_.output_dim(), options.hidden_width, 1, 1 + options.geo_features);
  m.color_mlp_ = Mlp(1 + options.geo_features + kShCoefficients, options.hidden_width,
                     options.color_hidden_layers, 3);
  m.mlp_params_.assign(m.density_mlp_.num_params() + m.color_mlp_.num_params(), 0.0f);
  return m;
}

void NerfModel::Initialize(uint64_t seed) {
  std::mt19937_64 rng(seed);
  grid_.Initialize(&rng);
  density_mlp_.Initialize(mlp_params_.data(), &rng);
  color_mlp_.Initialize(mlp_params_.data() + color_params_offset(), &rng);
}

void EvalBuffers::Reserve(const NerfModel& model, int n) {
  auto grow = [](std::vector<float>& v, size_t size) {
    if (v.size() < size) v.resize(size);
  };
  const size_t N = static_cast<size_t>(n);
  grow(enc, N * model.encoding_dim());
  grow(dens_out, N * model.density_out_dim());
  grow(color_in, N * model.color_in_dim());
  grow(rgb, N * 3);
  grow(scratch, std::max(model.density_mlp().ScratchSize(n), model.color_mlp().ScratchSize(n)));
  grow(hidden, model.density_mlp().ActivationsSize(n));
}

void EvalDensity(const NerfModel& model, const float* xyz, int n, float* sigma, EvalBuffers* b) {
  b->Reserve(model, n);
  const int E = model.encoding_dim();
  const int D = model.density_out_dim();
  model.grid().Encode(xyz, n, b->enc.data(), E);
  model.density_mlp().Forward(model.density_params(), b->enc.data(), n, b->dens_out.data(),
                              b->scratch.data());
  for (int i = 0; i < n; ++i) sigma[i] = model.Sigma(b->dens_out[static_cast<size_t>(i) * D]);
}

}  // namespace nerfvins::nerf
