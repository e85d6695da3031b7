// Scene lights, shadow maps and the sRGB transfer of the "lights" shading
// model (SCENE_FORMAT.md, `lighting.model: lights`).
//
// The lights model shades every pixel from its surface point p (world) and
// the normal n of its triangle, turned towards the viewer, in linear light:
//
//     E(p)   = ambient_rgb + sum_i color_i * max(0, n . l_i) * a_i(p) * V_i(p)
//     c(p)   = albedo_linear(p) * E(p)
//     pixel  = round(255 * srgb_encode(min(c(p), 1)))
//
// with l_i the unit vector from p to light i (a directional light: its fixed
// direction_to_light), a_i the attenuation (1 for a directional light;
// 1 / max(d, min_distance)^2 for a point light at distance d, whose color is
// the irradiance at 1 m), V_i in [0, 1] the visibility from the light's shadow
// map (1 without shadows), and albedo_linear = srgb_decode(texel / 255): the
// textures are sRGB-encoded reflectances, the output is sRGB-encoded (IEC
// 61966-2-1), so a white wall facing a light of color (1, 1, 1) at normal
// incidence renders 255.
//
// Shadow maps (Williams 1978, "Casting curved shadows on curved surfaces"):
// built once per scene from the triangles of meshes that cast shadows.
//   * directional light: one orthographic depth map looking along the light's
//     travel direction, covering the bounds of all scene vertices;
//   * point light: a cube map, six 90-degree perspective depth maps around the
//     light, each storing z along its face axis (perspective-correct).
// A lookup moves p along the normal by a texel (normal-offset shadowing, which
// removes self-shadowing "acne" on lit faces) and compares its depth with the
// map's, with a depth bias of 1.5 texels, using bilinear percentage-closer
// filtering (Reeves et al. 1987) over 2 x 2 texels; `softness_texels` > 0
// averages four such taps on a rotated grid of that radius (a soft penumbra).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::mesh {

/// sRGB decode (IEC 61966-2-1): encoded in [0, 1] -> linear in [0, 1].
double SrgbToLinear(double encoded);
/// sRGB encode: linear in [0, 1] -> encoded in [0, 1] (clamps outside).
double LinearToSrgb(double linear);

/// Lookup tables for the renderer's inner loop.
struct SrgbTables {
  /// Linear value of the encoded level i / 4 (i in [0, 1020]), for filtered
  /// texels (0..255 with fractions): linear = decode_q[round(4 * texel)].
  std::array<float, 1021> decode_q;
  /// Encoded 8-bit level of linear i / (kEncodeSize - 1).
  static constexpr int kEncodeSize = 16384;
  std::vector<uint8_t> encode;
  SrgbTables();
  float Decode(float texel_0_255) const {
    const float q = texel_0_255 * 4.0f;
    const int i = q <= 0.0f ? 0 : (q >= 1020.0f ? 1020 : static_cast<int>(q + 0.5f));
    return decode_q[i];
  }
  uint8_t Encode(float linear) const {
    const float q = linear * static_cast<float>(kEncodeSize - 1);
    const int i =
        q <= 0.0f ? 0 : (q >= kEncodeSize - 1 ? kEncodeSize - 1 : static_cast<int>(q + 0.5f));
    return encode[i];
  }
};
const SrgbTables& GetSrgbTables();

struct Light {
  enum class Type { kDirectional, kPoint };
  Type type = Type::kDirectional;
  /// Directional: unit vector from the scene towards the light (world frame).
  Vec3 direction_to_light = Vec3(0.0, 0.0, 1.0);
  /// Point: position in the world frame, metres.
  Vec3 position = Vec3::Zero();
  /// Linear RGB. Directional: irradiance on a surface facing the light.
  /// Point: irradiance at 1 m facing the light.
  std::array<float, 3> color_rgb{1.0f, 1.0f, 1.0f};
  /// Point: distances below this (metres) are clamped in 1 / d^2.
  double min_distance_m = 0.2;
  bool shadows = true;
  /// Texels per side of the shadow map (of each cube face for a point light),
  /// [64, 8192].
  int shadow_map_size = 2048;
  /// Radius of the shadow filter in texels, [0, 16]; 0 = hard (one bilinear
  /// 2 x 2 tap).
  double softness_texels = 1.0;
};

/// The depth map(s) of one light. Immutable after Build; lookups are
/// thread-safe.
class ShadowMap {
 public:
  /// Rasterizes the depth of the triangles `casters` (index triples into the
  /// world-frame `vertices`). A directional light's map covers the box
  /// [bounds_min, bounds_max] (all scene vertices).
  static std::unique_ptr<ShadowMap> Build(const Light& light, const std::vector<Vec3>& vertices,
                                          const std::vector<std::array<int, 3>>& casters,
                                          const Vec3& bounds_min, const Vec3& bounds_max);

  /// Fraction of the light that reaches world point p on a surface with unit
  /// normal n (facing the light), in [0, 1].
  float Visibility(const float p_world[3], const float n_world[3]) const;

  int size() const { return size_; }
  int num_faces() const { return static_cast<int>(faces_.size()); }
  /// Texels that some caster covers (for tests / statistics).
  int64_t covered_texels() const;

 private:
  // Face coordinates of a world point p: q = R (p - origin). Orthographic:
  // texel (q.x, q.y) * scale, depth q.z. Perspective (cube face): texel
  // ((q.x / q.z / kCubeExtent + 1) / 2, (q.y / q.z / kCubeExtent + 1) / 2) * size, depth q.z.
  struct Face {
    float R[9] = {};       // rows: the face's x, y, z axes in world coordinates
    float origin[3] = {};  // world point: the light (cube) or the map's corner (ortho)
    bool perspective = false;
    float scale = 1.0f;        // ortho: texels per metre
    std::vector<float> depth;  // size * size, +inf where no caster is
    // Per kBlock x kBlock block: 1 if a caster covers a texel of the block or
    // of its one-texel border (a bilinear tap whose corner texel is in an
    // empty block reads only +inf: lit, without touching `depth`).
    std::vector<uint8_t> occupied;
  };
  static constexpr int kBlock = 8;
  int blocks_ = 0;  // blocks per side
  void BuildOccupancy(Face* f) const;
  /// Bilinear percentage-closer test of depth z at texel coordinates (u, v).
  float Tap(const Face& f, float u, float v, float z, float bias) const;

  Light::Type type_ = Light::Type::kDirectional;
  int size_ = 0;
  float softness_ = 0.0f;
  float texel_m_ = 0.0f;  // ortho: metres per texel
  std::vector<Face> faces_;
};

}  // namespace nerfvins::mesh
