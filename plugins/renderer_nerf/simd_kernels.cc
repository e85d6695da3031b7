#include "plugins/renderer_nerf/simd_kernels.h"

#include <Eigen/Core>
#include <cstdlib>
#include <cstring>
#include <vector>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define NV_NERF_HAVE_X86_DISPATCH 1
#endif

namespace nerfvins::nerf {

void DenseForwardGeneric(const float* W, int M, int K, const float* X, int n, float* Y, bool relu) {
  Eigen::Map<const Eigen::MatrixXf> w(W, M, K);
  Eigen::Map<const Eigen::MatrixXf> x(X, K, n);
  Eigen::Map<Eigen::MatrixXf> y(Y, M, n);
  y.noalias() = w * x;
  if (relu) y = y.cwiseMax(0.0f);
}

void DenseBackwardInputGeneric(const float* W, int M, int K, const float* dZ, int n, float* dX) {
  Eigen::Map<const Eigen::MatrixXf> w(W, M, K);
  Eigen::Map<const Eigen::MatrixXf> dz(dZ, M, n);
  Eigen::Map<Eigen::MatrixXf> dx(dX, K, n);
  dx.noalias() = w.transpose() * dz;
}

void DenseAccumulateWeightGradGeneric(const float* dZ, int M, const float* A, int K, int n,
                                      float* dW) {
  Eigen::Map<const Eigen::MatrixXf> dz(dZ, M, n);
  Eigen::Map<const Eigen::MatrixXf> a(A, K, n);
  Eigen::Map<Eigen::MatrixXf> dw(dW, M, K);
  dw.noalias() += dz * a.transpose();
}

#ifdef NV_NERF_HAVE_X86_DISPATCH
namespace {

#define NV_AVX2 __attribute__((target("avx2,fma")))

// RB row blocks of 8 outputs, NS samples at a time: RB * NS accumulators.
template <int RB, int NS>
NV_AVX2 inline void Tile(const float* W, int M, int K, const float* X, float* Y, int row0,
                         bool relu) {
  __m256 acc[NS][RB];
  for (int s = 0; s < NS; ++s)
    for (int r = 0; r < RB; ++r) acc[s][r] = _mm256_setzero_ps();
  const float* w = W + row0;
  for (int k = 0; k < K; ++k, w += M) {
    __m256 wk[RB];
    for (int r = 0; r < RB; ++r) wk[r] = _mm256_loadu_ps(w + 8 * r);
    for (int s = 0; s < NS; ++s) {
      const __m256 xb = _mm256_broadcast_ss(X + static_cast<size_t>(s) * K + k);
      for (int r = 0; r < RB; ++r) acc[s][r] = _mm256_fmadd_ps(wk[r], xb, acc[s][r]);
    }
  }
  const __m256 zero = _mm256_setzero_ps();
  for (int s = 0; s < NS; ++s)
    for (int r = 0; r < RB; ++r) {
      __m256 v = acc[s][r];
      if (relu) v = _mm256_max_ps(v, zero);
      _mm256_storeu_ps(Y + static_cast<size_t>(s) * M + row0 + 8 * r, v);
    }
}

// M multiple of 8: row blocks of up to 32 rows; samples in groups.
template <int RB, int NS>
NV_AVX2 void RowsBlock(const float* W, int M, int K, const float* X, int n, float* Y, int row0,
                       bool relu) {
  int j = 0;
  for (; j + NS <= n; j += NS)
    Tile<RB, NS>(W, M, K, X + static_cast<size_t>(j) * K, Y + static_cast<size_t>(j) * M, row0,
                 relu);
  for (; j < n; ++j)
    Tile<RB, 1>(W, M, K, X + static_cast<size_t>(j) * K, Y + static_cast<size_t>(j) * M, row0,
                relu);
}

NV_AVX2 void DenseForwardAvx2Rows8(const float* W, int M, int K, const float* X, int n, float* Y,
                                   bool relu) {
  int row = 0;
  for (; row + 32 <= M; row += 32) RowsBlock<4, 3>(W, M, K, X, n, Y, row, relu);
  for (; row + 16 <= M; row += 16) RowsBlock<2, 6>(W, M, K, X, n, Y, row, relu);
  for (; row + 8 <= M; row += 8) RowsBlock<1, 8>(W, M, K, X, n, Y, row, relu);
}

// Small M (e.g. the 3 colour outputs), K multiple of 8: dot products of the
// rows of W (transposed once into Wt, row-major M x K) with each sample.
NV_AVX2 void DenseForwardAvx2Dots(const float* W, int M, int K, const float* X, int n, float* Y,
                                  bool relu) {
  float Wt[8 * 256];
  for (int r = 0; r < M; ++r)
    for (int k = 0; k < K; ++k) Wt[r * K + k] = W[static_cast<size_t>(k) * M + r];
  for (int j = 0; j < n; ++j) {
    const float* x = X + static_cast<size_t>(j) * K;
    for (int r = 0; r < M; ++r) {
      const float* wr = Wt + r * K;
      __m256 acc0 = _mm256_setzero_ps(), acc1 = _mm256_setzero_ps();
      int k = 0;
      for (; k + 16 <= K; k += 16) {
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(wr + k), _mm256_loadu_ps(x + k), acc0);
        acc1 = _mm256_fmadd_ps(_mm256_loadu_ps(wr + k + 8), _mm256_loadu_ps(x + k + 8), acc1);
      }
      for (; k + 8 <= K; k += 8)
        acc0 = _mm256_fmadd_ps(_mm256_loadu_ps(wr + k), _mm256_loadu_ps(x + k), acc0);
      const __m256 a = _mm256_add_ps(acc0, acc1);
      __m128 h = _mm_add_ps(_mm256_castps256_ps128(a), _mm256_extractf128_ps(a, 1));
      h = _mm_add_ps(h, _mm_movehl_ps(h, h));
      h = _mm_add_ss(h, _mm_shuffle_ps(h, h, 0x55));
      float v = _mm_cvtss_f32(h);
      if (relu && v < 0.0f) v = 0.0f;
      Y[static_cast<size_t>(j) * M + r] = v;
    }
  }
}

// dW tile of 8 RB rows x CB columns += sum_j dZ_j[rows] A_j[cols].
template <int RB, int CB>
NV_AVX2 inline void GradTile(const float* dZ, int M, const float* A, int K, int n, float* dW,
                             int r0, int c0) {
  __m256 acc[CB][RB];
  for (int c = 0; c < CB; ++c)
    for (int r = 0; r < RB; ++r) acc[c][r] = _mm256_setzero_ps();
  const float* dz = dZ + r0;
  const float* a = A + c0;
  for (int j = 0; j < n; ++j, dz += M, a += K) {
    __m256 z[RB];
    for (int r = 0; r < RB; ++r) z[r] = _mm256_loadu_ps(dz + 8 * r);
    for (int c = 0; c < CB; ++c) {
      const __m256 ab = _mm256_broadcast_ss(a + c);
      for (int r = 0; r < RB; ++r) acc[c][r] = _mm256_fmadd_ps(z[r], ab, acc[c][r]);
    }
  }
  for (int c = 0; c < CB; ++c)
    for (int r = 0; r < RB; ++r) {
      float* d = dW + static_cast<size_t>(c0 + c) * M + r0 + 8 * r;
      _mm256_storeu_ps(d, _mm256_add_ps(_mm256_loadu_ps(d), acc[c][r]));
    }
}

template <int RB>
NV_AVX2 void GradRows(const float* dZ, int M, const float* A, int K, int n, float* dW, int r0) {
  int c0 = 0;
  for (; c0 + 6 <= K; c0 += 6) GradTile<RB, 6>(dZ, M, A, K, n, dW, r0, c0);
  switch (K - c0) {
    case 5:
      GradTile<RB, 5>(dZ, M, A, K, n, dW, r0, c0);
      break;
    case 4:
      GradTile<RB, 4>(dZ, M, A, K, n, dW, r0, c0);
      break;
    case 3:
      GradTile<RB, 3>(dZ, M, A, K, n, dW, r0, c0);
      break;
    case 2:
      GradTile<RB, 2>(dZ, M, A, K, n, dW, r0, c0);
      break;
    case 1:
      GradTile<RB, 1>(dZ, M, A, K, n, dW, r0, c0);
      break;
    default:
      break;
  }
}

NV_AVX2 void DenseAccumulateWeightGradAvx2(const float* dZ, int M, const float* A, int K, int n,
                                           float* dW) {
  // Blocks of samples small enough that dZ and A of a block stay in L1/L2
  // while every tile of dW streams over them.
  constexpr int kBlock = 128;
  for (int j0 = 0; j0 < n; j0 += kBlock) {
    const int nb = n - j0 < kBlock ? n - j0 : kBlock;
    const float* dz = dZ + static_cast<size_t>(j0) * M;
    const float* a = A + static_cast<size_t>(j0) * K;
    int r0 = 0;
    for (; r0 + 16 <= M; r0 += 16) GradRows<2>(dz, M, a, K, nb, dW, r0);
    for (; r0 + 8 <= M; r0 += 8) GradRows<1>(dz, M, a, K, nb, dW, r0);
  }
}

using DenseFn = void (*)(const float*, int, int, const float*, int, float*, bool);

bool UseAvx2() {
  static const bool use = [] {
    const char* env = std::getenv("NERFVINS_NERF_SIMD");
    if (env != nullptr && std::strcmp(env, "generic") == 0) return false;
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return use;
}

}  // namespace

// 8 samples at a time: cell, hash / dense index and weights in SIMD, the 16
// table reads of a corner pair as gathers.
NV_AVX2 void EncodeLevelF2Avx2(int resolution, bool dense, uint32_t hash_mask, const float* table,
                               const float* xyz, int n, float* out, int out_stride) {
  const __m256 N = _mm256_set1_ps(static_cast<float>(resolution));
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  const __m256i nmax = _mm256_set1_epi32(resolution - 1);
  const __m256i mask = _mm256_set1_epi32(static_cast<int>(hash_mask));
  const __m256i one_i = _mm256_set1_epi32(1);
  const uint32_t sy = dense ? static_cast<uint32_t>(resolution + 1) : 2654435761u;
  const uint32_t sz =
      dense ? static_cast<uint32_t>(resolution + 1) * static_cast<uint32_t>(resolution + 1)
            : 805459861u;
  const __m256i vsy = _mm256_set1_epi32(static_cast<int>(sy)),
                vsz = _mm256_set1_epi32(static_cast<int>(sz));
  alignas(32) float px[8], py[8], pz[8], o0[8], o1[8];
  for (int i0 = 0; i0 < n; i0 += 8) {
    const int cnt = n - i0 < 8 ? n - i0 : 8;
    for (int k = 0; k < 8; ++k) {
      const int i = i0 + (k < cnt ? k : 0);
      px[k] = xyz[3 * i];
      py[k] = xyz[3 * i + 1];
      pz[k] = xyz[3 * i + 2];
    }
    __m256 f[3];
    __m256i c[3];
    const float* src[3] = {px, py, pz};
    for (int a = 0; a < 3; ++a) {
      // Clamp into [0, N] (max/min with the constant second: NaN -> 0).
      __m256 p = _mm256_mul_ps(_mm256_load_ps(src[a]), N);
      p = _mm256_min_ps(_mm256_max_ps(p, zero), N);
      __m256i ci = _mm256_cvttps_epi32(_mm256_floor_ps(p));
      ci = _mm256_min_epi32(ci, nmax);
      f[a] = _mm256_sub_ps(p, _mm256_cvtepi32_ps(ci));
      c[a] = ci;
    }
    const __m256i hx0 = c[0], hx1 = _mm256_add_epi32(c[0], one_i);
    const __m256i hy0 = _mm256_mullo_epi32(c[1], vsy), hy1 = _mm256_add_epi32(hy0, vsy);
    const __m256i hz0 = _mm256_mullo_epi32(c[2], vsz), hz1 = _mm256_add_epi32(hz0, vsz);
    const __m256 wx[2] = {_mm256_sub_ps(one, f[0]), f[0]};
    const __m256 wy[2] = {_mm256_sub_ps(one, f[1]), f[1]};
    const __m256 wz[2] = {_mm256_sub_ps(one, f[2]), f[2]};
    const __m256i hx[2] = {hx0, hx1}, hy[2] = {hy0, hy1}, hz[2] = {hz0, hz1};
    __m256 acc0 = zero, acc1 = zero;
    for (int corner = 0; corner < 8; ++corner) {
      const int bx = corner & 1, by = (corner >> 1) & 1, bz = (corner >> 2) & 1;
      __m256i row;
      if (dense) {
        row = _mm256_add_epi32(_mm256_add_epi32(hx[bx], hy[by]), hz[bz]);
      } else {
        row = _mm256_and_si256(_mm256_xor_si256(_mm256_xor_si256(hx[bx], hy[by]), hz[bz]), mask);
      }
      const __m256i e0 = _mm256_slli_epi32(row, 1);  // 2 features per row
      const __m256 g0 = _mm256_i32gather_ps(table, e0, 4);
      const __m256 g1 = _mm256_i32gather_ps(table + 1, e0, 4);
      const __m256 w = _mm256_mul_ps(_mm256_mul_ps(wx[bx], wy[by]), wz[bz]);
      acc0 = _mm256_fmadd_ps(w, g0, acc0);
      acc1 = _mm256_fmadd_ps(w, g1, acc1);
    }
    _mm256_store_ps(o0, acc0);
    _mm256_store_ps(o1, acc1);
    for (int k = 0; k < cnt; ++k) {
      float* o = out + static_cast<size_t>(i0 + k) * out_stride;
      o[0] = o0[k];
      o[1] = o1[k];
    }
  }
}

#define NV_AVX2_F16C __attribute__((target("avx2,fma,f16c")))

NV_AVX2_F16C void EncodeLevelF2HalfAvx2(int resolution, bool dense, uint32_t hash_mask,
                                        const uint16_t* table, const float* xyz, int n, float* out,
                                        int out_stride) {
  const __m256 N = _mm256_set1_ps(static_cast<float>(resolution));
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  const __m256i nmax = _mm256_set1_epi32(resolution - 1);
  const __m256i mask = _mm256_set1_epi32(static_cast<int>(hash_mask));
  const __m256i low16 = _mm256_set1_epi32(0xFFFF);
  const __m256i one_i = _mm256_set1_epi32(1);
  const uint32_t sy = dense ? static_cast<uint32_t>(resolution + 1) : 2654435761u;
  const uint32_t sz =
      dense ? static_cast<uint32_t>(resolution + 1) * static_cast<uint32_t>(resolution + 1)
            : 805459861u;
  const __m256i vsy = _mm256_set1_epi32(static_cast<int>(sy)),
                vsz = _mm256_set1_epi32(static_cast<int>(sz));
  const int* rows = reinterpret_cast<const int*>(table);
  alignas(32) float px[8], py[8], pz[8], o0[8], o1[8];
  for (int i0 = 0; i0 < n; i0 += 8) {
    const int cnt = n - i0 < 8 ? n - i0 : 8;
    for (int k = 0; k < 8; ++k) {
      const int i = i0 + (k < cnt ? k : 0);
      px[k] = xyz[3 * i];
      py[k] = xyz[3 * i + 1];
      pz[k] = xyz[3 * i + 2];
    }
    __m256 f[3];
    __m256i c[3];
    const float* src[3] = {px, py, pz};
    for (int a = 0; a < 3; ++a) {
      __m256 p = _mm256_mul_ps(_mm256_load_ps(src[a]), N);
      p = _mm256_min_ps(_mm256_max_ps(p, zero), N);
      __m256i ci = _mm256_cvttps_epi32(_mm256_floor_ps(p));
      ci = _mm256_min_epi32(ci, nmax);
      f[a] = _mm256_sub_ps(p, _mm256_cvtepi32_ps(ci));
      c[a] = ci;
    }
    const __m256i hy0 = _mm256_mullo_epi32(c[1], vsy), hz0 = _mm256_mullo_epi32(c[2], vsz);
    const __m256i hx[2] = {c[0], _mm256_add_epi32(c[0], one_i)};
    const __m256i hy[2] = {hy0, _mm256_add_epi32(hy0, vsy)};
    const __m256i hz[2] = {hz0, _mm256_add_epi32(hz0, vsz)};
    const __m256 wx[2] = {_mm256_sub_ps(one, f[0]), f[0]};
    const __m256 wy[2] = {_mm256_sub_ps(one, f[1]), f[1]};
    const __m256 wz[2] = {_mm256_sub_ps(one, f[2]), f[2]};
    __m256 acc0 = zero, acc1 = zero;
    for (int corner = 0; corner < 8; ++corner) {
      const int bx = corner & 1, by = (corner >> 1) & 1, bz = (corner >> 2) & 1;
      __m256i row;
      if (dense) {
        row = _mm256_add_epi32(_mm256_add_epi32(hx[bx], hy[by]), hz[bz]);
      } else {
        row = _mm256_and_si256(_mm256_xor_si256(_mm256_xor_si256(hx[bx], hy[by]), hz[bz]), mask);
      }
      // One 32-bit gather per corner: both halves of the row.
      const __m256i g = _mm256_i32gather_epi32(rows, row, 4);
      // [f0 x 4, f1 x 4 | f0 x 4, f1 x 4] -> [f0 x 8 | f1 x 8].
      const __m256i packed = _mm256_permute4x64_epi64(
          _mm256_packus_epi32(_mm256_and_si256(g, low16), _mm256_srli_epi32(g, 16)), 0xD8);
      const __m256 g0 = _mm256_cvtph_ps(_mm256_castsi256_si128(packed));
      const __m256 g1 = _mm256_cvtph_ps(_mm256_extracti128_si256(packed, 1));
      const __m256 w = _mm256_mul_ps(_mm256_mul_ps(wx[bx], wy[by]), wz[bz]);
      acc0 = _mm256_fmadd_ps(w, g0, acc0);
      acc1 = _mm256_fmadd_ps(w, g1, acc1);
    }
    _mm256_store_ps(o0, acc0);
    _mm256_store_ps(o1, acc1);
    for (int k = 0; k < cnt; ++k) {
      float* o = out + static_cast<size_t>(i0 + k) * out_stride;
      o[0] = o0[k];
      o[1] = o1[k];
    }
  }
}

NV_AVX2_F16C void FloatToHalfF16c(const float* src, size_t n, uint16_t* dst) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8)
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + i),
                     _mm256_cvtps_ph(_mm256_loadu_ps(src + i), _MM_FROUND_TO_NEAREST_INT));
  for (; i < n; ++i) dst[i] = _cvtss_sh(src[i], _MM_FROUND_TO_NEAREST_INT);
}

bool UseF16c() {
  static const bool use = [] {
    if (!UseAvx2()) return false;
    __builtin_cpu_init();
    return static_cast<bool>(__builtin_cpu_supports("f16c"));
  }();
  return use;
}

void DenseForward(const float* W, int M, int K, const float* X, int n, float* Y, bool relu) {
  if (n > 0 && UseAvx2()) {
    if (M % 8 == 0) return DenseForwardAvx2Rows8(W, M, K, X, n, Y, relu);
    if (M <= 8 && K % 8 == 0 && K <= 256) return DenseForwardAvx2Dots(W, M, K, X, n, Y, relu);
  }
  DenseForwardGeneric(W, M, K, X, n, Y, relu);
}

void DenseBackwardInput(const float* W, int M, int K, const float* dZ, int n, float* dX) {
  if (n > 0 && UseAvx2() && (K % 8 == 0 || (K <= 8 && M % 8 == 0 && M <= 256))) {
    // W^T as a K x M column-major matrix is W read row-major.
    thread_local std::vector<float> Wt;
    Wt.resize(static_cast<size_t>(M) * K);
    for (int k = 0; k < K; ++k)
      for (int m = 0; m < M; ++m)
        Wt[static_cast<size_t>(m) * K + k] = W[static_cast<size_t>(k) * M + m];
    return DenseForward(Wt.data(), K, M, dZ, n, dX, false);
  }
  DenseBackwardInputGeneric(W, M, K, dZ, n, dX);
}

void DenseAccumulateWeightGrad(const float* dZ, int M, const float* A, int K, int n, float* dW) {
  if (n > 0 && UseAvx2() && M % 8 == 0) return DenseAccumulateWeightGradAvx2(dZ, M, A, K, n, dW);
  DenseAccumulateWeightGradGeneric(dZ, M, A, K, n, dW);
}

bool EncodeLevelF2Simd(int resolution, bool dense, uint32_t hash_mask, const float* table,
                       const float* xyz, int n, float* out, int out_stride) {
  if (!UseAvx2()) return false;
  // Row indices times 2 must stay below 2^31 for the 32-bit gathers.
  EncodeLevelF2Avx2(resolution, dense, hash_mask, table, xyz, n, out, out_stride);
  return true;
}

bool EncodeLevelF2HalfSimd(int resolution, bool dense, uint32_t hash_mask, const uint16_t* table,
                           const float* xyz, int n, float* out, int out_stride) {
  if (!UseF16c()) return false;
  EncodeLevelF2HalfAvx2(resolution, dense, hash_mask, table, xyz, n, out, out_stride);
  return true;
}

bool FloatToHalf(const float* src, size_t n, uint16_t* dst) {
  if (!UseF16c()) return false;
  FloatToHalfF16c(src, n, dst);
  return true;
}

bool SimdAvx2Enabled() { return UseAvx2(); }

const char* SimdImplementation() { return UseAvx2() ? "avx2-fma" : "generic"; }

#else

bool EncodeLevelF2Simd(int, bool, uint32_t, const float*, const float*, int, float*, int) {
  return false;
}
bool EncodeLevelF2HalfSimd(int, bool, uint32_t, const uint16_t*, const float*, int, float*, int) {
  return false;
}
bool FloatToHalf(const float*, size_t, uint16_t*) { return false; }
bool SimdAvx2Enabled() { return false; }

void DenseBackwardInput(const float* W, int M, int K, const float* dZ, int n, float* dX) {
  DenseBackwardInputGeneric(W, M, K, dZ, n, dX);
}
void DenseAccumulateWeightGrad(const float* dZ, int M, const float* A, int K, int n, float* dW) {
  DenseAccumulateWeightGradGeneric(dZ, M, A, K, n, dW);
}

void DenseForward(const float* W, int M, int K, const float* X, int n, float* Y, bool relu) {
  DenseForwardGeneric(W, M, K, X, n, Y, relu);
}
const char* SimdImplementation() { return "generic"; }

#endif

}  // namespace nerfvins::nerf
