// Dense layer kernels with run-time CPU dispatch.
//
// The project builds for x86-64-v2 (SSE4.2) by default, so Eigen's products
// use 4-wide SSE without FMA. The hot products of the radiance field (small
// weight matrices times long batches) run 2-3x faster with AVX2 + FMA; this
// file provides them as functions compiled with __attribute__((target)) and
// chosen at run time when the CPU has AVX2 and FMA. They use intrinsics only
// (no shared inline templates), so no AVX instruction can leak into code paths
// that run on older CPUs. Without AVX2/FMA (or with NERFVINS_NERF_SIMD=generic
// in the environment) the Eigen implementation runs instead.
//
// Layouts: column-major. W is M x K (column k at W + k M), X is K x n (sample
// j at X + j K), Y is M x n.
#pragma once

#include <cstddef>
#include <cstdint>

namespace nerfvins::nerf {

/// Y = W X, with ReLU applied to Y when relu is true.
void DenseForward(const float* W, int M, int K, const float* X, int n, float* Y, bool relu);

/// The Eigen implementation (reference for the tests).
void DenseForwardGeneric(const float* W, int M, int K, const float* X, int n, float* Y, bool relu);

/// dX = W^T dZ (K x n) for W (M x K) and dZ (M x n): the input gradient of Y = W X.
void DenseBackwardInput(const float* W, int M, int K, const float* dZ, int n, float* dX);
void DenseBackwardInputGeneric(const float* W, int M, int K, const float* dZ, int n, float* dX);

/// dW += dZ A^T (M x K) for dZ (M x n) and A (K x n): the weight gradient of Y = W A.
void DenseAccumulateWeightGrad(const float* dZ, int M, const float* A, int K, int n, float* dW);
void DenseAccumulateWeightGradGeneric(const float* dZ, int M, const float* A, int K, int n,
                                      float* dW);

/// One level of the hash encoding with 2 features per entry (hash_grid.h):
/// out[i * out_stride + 0, 1] = trilinear interpolation of the table at
/// xyz[3 i .. 3 i + 2] * resolution. Returns false (nothing written) when the
/// CPU has no AVX2/FMA; the caller then runs its scalar code.
bool EncodeLevelF2Simd(int resolution, bool dense, uint32_t hash_mask, const float* table,
                       const float* xyz, int n, float* out, int out_stride);

/// As EncodeLevelF2Simd with the table in IEEE half precision (2 halves per
/// row, feature 0 in the low 16 bits). Needs AVX2 + FMA + F16C; returns false
/// (nothing written) otherwise.
bool EncodeLevelF2HalfSimd(int resolution, bool dense, uint32_t hash_mask, const uint16_t* table,
                           const float* xyz, int n, float* out, int out_stride);

/// float -> IEEE half (round to nearest even); false without F16C.
bool FloatToHalf(const float* src, size_t n, uint16_t* dst);

/// Whether the AVX2 + FMA kernels are used.
bool SimdAvx2Enabled();

/// Name of the implementation DenseForward uses ("avx2-fma" or "generic").
const char* SimdImplementation();

}  // namespace nerfvins::nerf
