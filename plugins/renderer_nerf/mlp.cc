#include "plugins/renderer_nerf/mlp.h"

#include <cmath>

#include "plugins/renderer_nerf/simd_kernels.h"

namespace nerfvins::nerf {

Mlp::Mlp(int input_dim, int hidden_dim, int hidden_layers, int output_dim)
    : input_dim_(input_dim),
      hidden_dim_(hidden_dim),
      hidden_layers_(hidden_layers),
      output_dim_(output_dim) {}

size_t Mlp::LayerOffset(int k) const {
  size_t off = 0;
  for (int i = 0; i < k; ++i) off += static_cast<size_t>(LayerIn(i)) * LayerOut(i);
  return off;
}

void Mlp::Initialize(float* params, std::mt19937_64* rng) const {
  for (int k = 0; k < num_layers(); ++k) {
    const int in = LayerIn(k), out = LayerOut(k);
    const bool hidden = k < hidden_layers_;
    const float limit = hidden ? std::sqrt(6.0f / in) : std::sqrt(6.0f / (in + out));
    std::uniform_real_distribution<float> u(-limit, limit);
    float* w = params + LayerOffset(k);
    for (int i = 0; i < in * out; ++i) w[i] = u(*rng);
  }
}

void Mlp::Forward(const float* params, const float* in, int n, float* out, float* scratch) const {
  if (n <= 0) return;
  const float* a_prev = in;
  float* bufs[2] = {scratch, scratch + static_cast<size_t>(hidden_dim_) * n};
  for (int k = 0; k < num_layers(); ++k) {
    const int li = LayerIn(k), lo = LayerOut(k);
    const float* W = params + LayerOffset(k);
    if (k == hidden_layers_) {
      DenseForward(W, lo, li, a_prev, n, out, false);
    } else {
      float* dst = bufs[k & 1];
      DenseForward(W, lo, li, a_prev, n, dst, true);
      a_prev = dst;
    }
  }
}

void Mlp::ForwardTrain(const float* params, const float* in, int n, float* activations,
                       float* out) const {
  if (n <= 0) return;
  const float* a_prev = in;
  for (int k = 0; k < num_layers(); ++k) {
    const int li = LayerIn(k), lo = LayerOut(k);
    const float* W = params + LayerOffset(k);
    if (k == hidden_layers_) {
      DenseForward(W, lo, li, a_prev, n, out, false);
    } else {
      float* dst = activations + static_cast<size_t>(k) * hidden_dim_ * n;
      DenseForward(W, lo, li, a_prev, n, dst, true);
      a_prev = dst;
    }
  }
}

void Mlp::Backward(const float* params, const float* in, const float* activations,
                   const float* d_out, int n, float* d_params, float* d_in, float* scratch) const {
  if (n <= 0) return;
  float* bufs[2] = {scratch, scratch + static_cast<size_t>(hidden_dim_) * n};
  const float* dz = d_out;  // dZ of the current layer
  for (int k = num_layers() - 1; k >= 0; --k) {
    const int li = LayerIn(k), lo = LayerOut(k);
    const float* W = params + LayerOffset(k);
    const float* a_in = k == 0 ? in : activations + static_cast<size_t>(k - 1) * hidden_dim_ * n;
    DenseAccumulateWeightGrad(dz, lo, a_in, li, n, d_params + LayerOffset(k));
    if (k == 0) {
      if (d_in != nullptr) DenseBackwardInput(W, lo, li, dz, n, d_in);
      break;
    }
    // d loss / d A_{k-1}, then through the ReLU of layer k-1 (A_{k-1} > 0).
    float* dst = bufs[k & 1];
    DenseBackwardInput(W, lo, li, dz, n, dst);
    const size_t count = static_cast<size_t>(li) * n;
    for (size_t i = 0; i < count; ++i) dst[i] = a_in[i] > 0.0f ? dst[i] : 0.0f;
    dz = dst;
  }
}

}  // namespace nerfvins::nerf
