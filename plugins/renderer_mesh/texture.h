// Textures with a mipmap pyramid and bilinear / trilinear sampling.
//
// Texture coordinates follow OBJ (SCENE_FORMAT.md): (0, 0) is the bottom-left
// corner of the image, u to the right, v up; (1, 1) the top-right corner.
// Level l has size (w_l, h_l) = (max(1, w_{l-1} / 2), max(1, h_{l-1} / 2)) and
// is an area (box) average of level l-1. At level l the continuous texel
// position of (u, v) is
//     x = u w_l - 0.5,   y = (1 - v) h_l - 0.5      (texel centres at integers)
// so every level covers the same [0,1]^2 square.
//
// Level of detail: lod = log2(rho), rho = the larger length of the screen
// derivatives d(x, y)/d(pixel u) and d(x, y)/d(pixel v) in level-0 texels
// (the OpenGL rule). Trilinear filtering blends the two levels around lod.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

#if defined(__SSE4_1__)
#include <smmintrin.h>
#define NERFVINS_MESH_SSE41 1
#endif

namespace nerfvins::mesh {

enum class TextureWrap { kRepeat, kClamp };
enum class TextureFilter { kNearest, kBilinear, kTrilinear };

Result<TextureWrap> ParseTextureWrap(const std::string& s);
Result<TextureFilter> ParseTextureFilter(const std::string& s);

class Texture {
 public:
  /// Loads an 8-bit grey / RGB / RGBA PNG or JPEG (alpha ignored) and builds
  /// the mipmaps. Errors name the file.
  static Result<std::shared_ptr<const Texture>> Load(const std::string& path);
  /// From tightly packed RGB8 rows (top row first).
  static std::shared_ptr<const Texture> FromRgb(const uint8_t* rgb, int width, int height);

  int levels() const { return static_cast<int>(levels_.size()); }
  int width(int level = 0) const { return levels_[level].w; }
  int height(int level = 0) const { return levels_[level].h; }

  /// RGB in [0, 255] at texture coordinates (u, v) with level of detail `lod`.
  inline void Sample(float u, float v, float lod, TextureWrap wrap, TextureFilter filter,
                     float rgb[3]) const;
  /// The same into a 16-byte aligned float[4] (R, G, B, 0): the renderer's fast path.
  inline void SampleRgba(float u, float v, float lod, TextureWrap wrap, TextureFilter filter,
                         float* rgba) const;

 private:
  struct Level {
    int w = 0, h = 0;
    float wf = 0, hf = 0;          // w, h as float
    std::vector<uint32_t> texels;  // R | G << 8 | B << 16, row-major, top row first
  };
  void BuildMipmaps();
  // u, v already wrapped into [0, 1] for kRepeat. rgba: 16-byte aligned float[4].
  inline void Bilinear(int level, float u, float v, TextureWrap wrap, float* rgba) const;
  inline void Nearest(float u, float v, TextureWrap wrap, float* rgba) const;
#if defined(NERFVINS_MESH_SSE41)
  // Both levels of a trilinear tap at once (SSE4.1): (1 - f) level l + f level l + 1.
  inline void TrilinearSse(int l, float f, float u, float v, TextureWrap wrap, float* rgba) const;
#endif
  std::vector<Level> levels_;
};

// ---------------------------------------------------------------------------

namespace detail {
/// Keeps a repeat-wrapped coordinate near [0, 1) so float precision holds.
inline float Fract(float t) { return t - std::floor(t); }
}  // namespace detail

inline void Texture::Nearest(float u, float v, TextureWrap, float* rgba) const {
  const Level& L = levels_[0];
  const int x = std::clamp(static_cast<int>(std::floor(u * L.wf)), 0, L.w - 1);
  const int y = std::clamp(static_cast<int>(std::floor((1.0f - v) * L.hf)), 0, L.h - 1);
  const uint32_t t = L.texels[static_cast<size_t>(y) * L.w + x];
  rgba[0] = static_cast<float>(t & 0xFF);
  rgba[1] = static_cast<float>((t >> 8) & 0xFF);
  rgba[2] = static_cast<float>((t >> 16) & 0xFF);
  rgba[3] = 0.0f;
}

inline void Texture::Bilinear(int level, float u, float v, TextureWrap wrap, float* rgba) const {
  const Level& L = levels_[level];
  const float x = u * L.wf - 0.5f;
  const float y = (1.0f - v) * L.hf - 0.5f;
  const float xf = std::floor(x), yf = std::floor(y);
  const float ax = x - xf, ay = y - yf;
  int xa = static_cast<int>(xf), ya = static_cast<int>(yf);
  int xb = xa + 1, yb = ya + 1;
  if (wrap == TextureWrap::kRepeat) {
    // u, v in [0, 1] so xa in [-1, w - 1] and xb in [0, w]: one compare wraps.
    xa = xa < 0 ? L.w - 1 : xa;
    xb = xb >= L.w ? xb - L.w : xb;
    ya = ya < 0 ? L.h - 1 : ya;
    yb = yb >= L.h ? yb - L.h : yb;
  } else {
    xa = std::clamp(xa, 0, L.w - 1);
    xb = std::clamp(xb, 0, L.w - 1);
    ya = std::clamp(ya, 0, L.h - 1);
    yb = std::clamp(yb, 0, L.h - 1);
  }
  const uint32_t* ra = L.texels.data() + static_cast<size_t>(ya) * L.w;
  const uint32_t* rb = L.texels.data() + static_cast<size_t>(yb) * L.w;
  const uint32_t t00 = ra[xa], t01 = ra[xb], t10 = rb[xa], t11 = rb[xb];
  const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
#if defined(NERFVINS_MESH_SSE41)
  auto unpack = [](uint32_t t) {
    return _mm_cvtepi32_ps(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(static_cast<int>(t))));
  };
  const __m128 acc = _mm_add_ps(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(w00), unpack(t00)),
                                           _mm_mul_ps(_mm_set1_ps(w01), unpack(t01))),
                                _mm_add_ps(_mm_mul_ps(_mm_set1_ps(w10), unpack(t10)),
                                           _mm_mul_ps(_mm_set1_ps(w11), unpack(t11))));
  _mm_store_ps(rgba, acc);
#else
  for (int c = 0; c < 3; ++c) {
    const int s = 8 * c;
    rgba[c] =
        w00 * static_cast<float>((t00 >> s) & 0xFF) + w01 * static_cast<float>((t01 >> s) & 0xFF) +
        w10 * static_cast<float>((t10 >> s) & 0xFF) + w11 * static_cast<float>((t11 >> s) & 0xFF);
  }
  rgba[3] = 0.0f;
#endif
}

inline void Texture::SampleRgba(float u, float v, float lod, TextureWrap wrap, TextureFilter filter,
                                float* rgba) const {
  if (wrap == TextureWrap::kRepeat) {
    u = detail::Fract(u);
    v = detail::Fract(v);
  }
  if (filter == TextureFilter::kNearest) return Nearest(u, v, wrap, rgba);
  if (filter == TextureFilter::kBilinear || !(lod > 0.0f) || levels_.size() == 1)
    return Bilinear(0, u, v, wrap, rgba);
  const int max_level = static_cast<int>(levels_.size()) - 1;
  if (lod >= static_cast<float>(max_level)) return Bilinear(max_level, u, v, wrap, rgba);
  const int l0 = static_cast<int>(lod);
  const float f = lod - static_cast<float>(l0);
  if (f < 1e-3f) return Bilinear(l0, u, v, wrap, rgba);
#if defined(NERFVINS_MESH_SSE41)
  return TrilinearSse(l0, f, u, v, wrap, rgba);
#endif
  Bilinear(l0, u, v, wrap, rgba);
  alignas(16) float b[4];
  Bilinear(l0 + 1, u, v, wrap, b);
  for (int c = 0; c < 3; ++c) rgba[c] += f * (b[c] - rgba[c]);
}

#if defined(NERFVINS_MESH_SSE41)
inline void Texture::TrilinearSse(int l, float f, float u, float v, TextureWrap wrap,
                                  float* rgba) const {
  const Level& A = levels_[l];
  const Level& B = levels_[l + 1];
  // Lanes: [x_A, y_A, x_B, y_B] continuous texel positions (see the header).
  const __m128 uv = _mm_set_ps(1.0f - v, u, 1.0f - v, u);
  const __m128 size = _mm_set_ps(B.hf, B.wf, A.hf, A.wf);
  const __m128 p = _mm_sub_ps(_mm_mul_ps(uv, size), _mm_set1_ps(0.5f));
  const __m128 pf = _mm_floor_ps(p);
  const __m128 a = _mm_sub_ps(p, pf);  // fractional parts
  const __m128i dim = _mm_set_epi32(B.h, B.w, A.h, A.w);
  const __m128i one = _mm_set1_epi32(1);
  const __m128i dim1 = _mm_sub_epi32(dim, one);
  __m128i i0 = _mm_cvttps_epi32(pf);
  __m128i i1 = _mm_add_epi32(i0, one);
  if (wrap == TextureWrap::kRepeat) {
    // Coordinates are in [0, 1]: i0 in [-1, n - 1], i1 in [0, n].
    const __m128i neg = _mm_cmplt_epi32(i0, _mm_setzero_si128());
    i0 = _mm_or_si128(_mm_and_si128(neg, dim1), _mm_andnot_si128(neg, i0));
    i1 = _mm_sub_epi32(i1, _mm_and_si128(_mm_cmpgt_epi32(i1, dim1), dim));
  } else {
    i0 = _mm_min_epi32(_mm_max_epi32(i0, _mm_setzero_si128()), dim1);
    i1 = _mm_min_epi32(_mm_max_epi32(i1, _mm_setzero_si128()), dim1);
  }
  alignas(16) int32_t c0[4], c1[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(c0), i0);
  _mm_store_si128(reinterpret_cast<__m128i*>(c1), i1);
  alignas(16) float fr[4];
  _mm_store_ps(fr, a);
  auto unpack = [](uint32_t t) {
    return _mm_cvtepi32_ps(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(static_cast<int>(t))));
  };
  auto level = [&](const Level& L, int xa, int ya, int xb, int yb, float ax, float ay,
                   float scale) {
    const uint32_t* ra = L.texels.data() + static_cast<size_t>(ya) * L.w;
    const uint32_t* rb = L.texels.data() + static_cast<size_t>(yb) * L.w;
    const float bx = 1.0f - ax, by = 1.0f - ay;
    return _mm_add_ps(_mm_add_ps(_mm_mul_ps(_mm_set1_ps(scale * bx * by), unpack(ra[xa])),
                                 _mm_mul_ps(_mm_set1_ps(scale * ax * by), unpack(ra[xb]))),
                      _mm_add_ps(_mm_mul_ps(_mm_set1_ps(scale * bx * ay), unpack(rb[xa])),
                                 _mm_mul_ps(_mm_set1_ps(scale * ax * ay), unpack(rb[xb]))));
  };
  const __m128 ta = level(A, c0[0], c0[1], c1[0], c1[1], fr[0], fr[1], 1.0f - f);
  const __m128 tb = level(B, c0[2], c0[3], c1[2], c1[3], fr[2], fr[3], f);
  _mm_store_ps(rgba, _mm_add_ps(ta, tb));
}
#endif

inline void Texture::Sample(float u, float v, float lod, TextureWrap wrap, TextureFilter filter,
                            float rgb[3]) const {
  alignas(16) float rgba[4];
  SampleRgba(u, v, lod, wrap, filter, rgba);
  rgb[0] = rgba[0], rgb[1] = rgba[1], rgb[2] = rgba[2];
}

}  // namespace nerfvins::mesh
