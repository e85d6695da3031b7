// A small fully connected network evaluated on batches as matrix products
// (Eigen, float32): input -> [hidden, ReLU] x hidden_layers -> output (linear).
// No biases (as the networks of Mueller et al. 2022, section 4: the encoding
// supplies the constant terms).
//
// Layouts: batches are column-major matrices with one column per sample
// (features x n). Layer k has the weight W_k (out_k x in_k, column-major)
// stored at params + LayerOffset(k).
//
//   forward   Z_k = W_k A_{k-1},  A_k = relu(Z_k) (hidden) or Z_k (output),  A_0 = input
//   backward  dZ_k = dA_k * [A_k > 0] (hidden),  dW_k += dZ_k A_{k-1}^T,  dA_{k-1} = W_k^T dZ_k
#pragma once

#include <cstddef>
#include <random>

namespace nerfvins::nerf {

class Mlp {
 public:
  Mlp() = default;
  Mlp(int input_dim, int hidden_dim, int hidden_layers, int output_dim);

  int input_dim() const { return input_dim_; }
  int hidden_dim() const { return hidden_dim_; }
  int hidden_layers() const { return hidden_layers_; }
  int output_dim() const { return output_dim_; }
  int num_layers() const { return hidden_layers_ + 1; }
  int LayerIn(int k) const { return k == 0 ? input_dim_ : hidden_dim_; }
  int LayerOut(int k) const { return k == hidden_layers_ ? output_dim_ : hidden_dim_; }
  size_t LayerOffset(int k) const;
  size_t num_params() const { return LayerOffset(num_layers()); }

  /// He-uniform for the ReLU layers, Glorot-uniform for the output layer.
  void Initialize(float* params, std::mt19937_64* rng) const;

  /// Inference. in: input_dim x n, out: output_dim x n. scratch: ScratchSize(n) floats.
  void Forward(const float* params, const float* in, int n, float* out, float* scratch) const;
  size_t ScratchSize(int n) const { return 2 * static_cast<size_t>(hidden_dim_) * n; }

  /// Training forward: keeps the hidden activations (ActivationsSize(n) floats).
  void ForwardTrain(const float* params, const float* in, int n, float* activations,
                    float* out) const;
  size_t ActivationsSize(int n) const {
    return static_cast<size_t>(hidden_layers_) * hidden_dim_ * n;
  }

  /// Backward pass for d loss / d out (output_dim x n): accumulates d loss / d
  /// params into d_params and writes d loss / d in (input_dim x n) if d_in is
  /// not null. scratch: ScratchSize(n) floats.
  void Backward(const float* params, const float* in, const float* activations, const float* d_out,
                int n, float* d_params, float* d_in, float* scratch) const;

 private:
  int input_dim_ = 0;
  int hidden_dim_ = 0;
  int hidden_layers_ = 0;
  int output_dim_ = 0;
};

}  // namespace nerfvins::nerf
