#include "plugins/renderer_mesh/lighting.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace nerfvins::mesh {

namespace {

/// Cube faces cover tan(half angle) = kCubeExtent (a little over 45 degrees)
/// so that the filter taps of a lookup near a face border stay on the face.
constexpr float kCubeExtent = 1.08f;
/// Near plane of the cube faces, metres.
constexpr double kCubeNear = 0.01;
constexpr float kInf = std::numeric_limits<float>::infinity();

struct V3 {
  double x, y, z;
};

V3 ToFace(const float R[9], const float origin[3], const Vec3& p) {
  const double dx = p.x() - origin[0], dy = p.y() - origin[1], dz = p.z() - origin[2];
  return {R[0] * dx + R[1] * dy + R[2] * dz, R[3] * dx + R[4] * dy + R[5] * dz,
          R[6] * dx + R[7] * dy + R[8] * dz};
}

void SetRows(const Vec3& x, const Vec3& y, const Vec3& z, float R[9]) {
  for (int a = 0; a < 3; ++a) {
    R[a] = static_cast<float>(x[a]);
    R[3 + a] = static_cast<float>(y[a]);
    R[6 + a] = static_cast<float>(z[a]);
  }
}

/// Rasterizes a screen-space triangle (sx, sy) with per-vertex values w into
/// `depth` (size x size), keeping the minimum depth. Orthographic: w is the
/// depth (affine). Perspective: w = 1 / z is affine and depth = 1 / w.
void RasterTriangle(const double sx[3], const double sy[3], const double w[3], bool perspective,
                    int size, std::vector<float>* depth) {
  const double area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
  if (!(std::abs(area) > 1e-12)) return;
  const double x0 = std::min({sx[0], sx[1], sx[2]}), x1 = std::max({sx[0], sx[1], sx[2]});
  const double y0 = std::min({sy[0], sy[1], sy[2]}), y1 = std::max({sy[0], sy[1], sy[2]});
  if (x1 < 0 || y1 < 0 || x0 > size || y0 > size) return;
  const int i0 = std::max(0, static_cast<int>(std::floor(x0 - 0.5)));
  const int i1 = std::min(size - 1, static_cast<int>(std::ceil(x1 - 0.5)));
  const int j0 = std::max(0, static_cast<int>(std::floor(y0 - 0.5)));
  const int j1 = std::min(size - 1, static_cast<int>(std::ceil(y1 - 0.5)));
  const double inv_area = 1.0 / area;
  // Inclusive edge test with a small tolerance, so that neighbouring
  // triangles leave no light-leaking gaps along their shared edge.
  const double tol = -1e-7;
  for (int j = j0; j <= j1; ++j) {
    const double py = j + 0.5;
    for (int i = i0; i <= i1; ++i) {
      const double px = i + 0.5;
      const double b0 = ((sx[1] - px) * (sy[2] - py) - (sx[2] - px) * (sy[1] - py)) * inv_area;
      const double b1 = ((sx[2] - px) * (sy[0] - py) - (sx[0] - px) * (sy[2] - py)) * inv_area;
      const double b2 = 1.0 - b0 - b1;
      if (b0 < tol || b1 < tol || b2 < tol) continue;
      const double wi = b0 * w[0] + b1 * w[1] + b2 * w[2];
      const double z = perspective ? 1.0 / wi : wi;
      if (!(z > 0.0) && perspective) continue;
      float& d = (*depth)[static_cast<size_t>(j) * size + i];
      d = std::min(d, static_cast<float>(z));
    }
  }
}

}  // namespace

double SrgbToLinear(double e) {
  e = std::clamp(e, 0.0, 1.0);
  return e <= 0.04045 ? e / 12.92 : std::pow((e + 0.055) / 1.055, 2.4);
}

double LinearToSrgb(double l) {
  l = std::clamp(l, 0.0, 1.0);
  return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}

SrgbTables::SrgbTables() : encode(kEncodeSize) {
  for (size_t i = 0; i < decode_q.size(); ++i)
    decode_q[i] = static_cast<float>(SrgbToLinear(static_cast<double>(i) / 1020.0));
  for (int i = 0; i < kEncodeSize; ++i)
    encode[i] = static_cast<uint8_t>(
        std::lround(255.0 * LinearToSrgb(static_cast<double>(i) / (kEncodeSize - 1))));
}

const SrgbTables& GetSrgbTables() {
  static const SrgbTables tables;
  return tables;
}

std::unique_ptr<ShadowMap> ShadowMap::Build(const Light& light, const std::vector<Vec3>& vertices,
                                            const std::vector<std::array<int, 3>>& casters,
                                            const Vec3& bounds_min, const Vec3& bounds_max) {
  auto map = std::make_unique<ShadowMap>();
  map->type_ = light.type;
  map->size_ = light.shadow_map_size;
  map->softness_ = static_cast<float>(light.softness_texels);
  const int S = map->size_;
  if (light.type == Light::Type::kDirectional) {
    // Face z = the light's travel direction; x, y perpendicular.
    const Vec3 z = -light.direction_to_light.normalized();
    const Vec3 helper = std::abs(z.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitX();
    const Vec3 x = helper.cross(z).normalized();
    const Vec3 y = z.cross(x);
    Face f;
    f.perspective = false;
    SetRows(x, y, z, f.R);
    // Extent of the bounds box in face axes.
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    for (int c = 0; c < 8; ++c) {
      const Vec3 p((c & 1) ? bounds_max.x() : bounds_min.x(),
                   (c & 2) ? bounds_max.y() : bounds_min.y(),
                   (c & 4) ? bounds_max.z() : bounds_min.z());
      const double q[3] = {x.dot(p), y.dot(p), z.dot(p)};
      for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], q[a]), hi[a] = std::max(hi[a], q[a]);
    }
    const double margin = 0.01;  // metres
    for (int a = 0; a < 3; ++a) lo[a] -= margin, hi[a] += margin;
    const Vec3 origin = lo[0] * x + lo[1] * y + lo[2] * z;
    for (int a = 0; a < 3; ++a) f.origin[a] = static_cast<float>(origin[a]);
    const double extent = std::max(hi[0] - lo[0], hi[1] - lo[1]);
    f.scale = static_cast<float>(S / extent);
    f.depth.assign(static_cast<size_t>(S) * S, kInf);
    for (const auto& t : casters) {
      double sx[3], sy[3], w[3];
      for (int k = 0; k < 3; ++k) {
        const V3 q = ToFace(f.R, f.origin, vertices[t[k]]);
        sx[k] = q.x * f.scale;
        sy[k] = q.y * f.scale;
        w[k] = q.z;
      }
      RasterTriangle(sx, sy, w, false, S, &f.depth);
    }
    map->texel_m_ = static_cast<float>(extent / S);
    map->blocks_ = (S + kBlock - 1) / kBlock;
    map->BuildOccupancy(&f);
    map->faces_.push_back(std::move(f));
    return map;
  }

  // Point light: cube faces +x, -x, +y, -y, +z, -z (axis = face z).
  map->blocks_ = (S + kBlock - 1) / kBlock;
  const Vec3 axes[6] = {Vec3::UnitX(),  -Vec3::UnitX(), Vec3::UnitY(),
                        -Vec3::UnitY(), Vec3::UnitZ(),  -Vec3::UnitZ()};
  for (int fi = 0; fi < 6; ++fi) {
    const Vec3 z = axes[fi];
    const Vec3 helper = std::abs(z.z()) < 0.9 ? Vec3::UnitZ() : Vec3::UnitY();
    const Vec3 x = helper.cross(z).normalized();
    const Vec3 y = z.cross(x);
    Face f;
    f.perspective = true;
    SetRows(x, y, z, f.R);
    for (int a = 0; a < 3; ++a) f.origin[a] = static_cast<float>(light.position[a]);
    f.depth.assign(static_cast<size_t>(S) * S, kInf);
    for (const auto& t : casters) {
      V3 q[3];
      for (int k = 0; k < 3; ++k) q[k] = ToFace(f.R, f.origin, vertices[t[k]]);
      // Clip against z >= near (Sutherland-Hodgman), fan-triangulate.
      V3 poly[4];
      int n = 0;
      for (int k = 0; k < 3; ++k) {
        const V3& a = q[k];
        const V3& b = q[(k + 1) % 3];
        const bool a_in = a.z >= kCubeNear, b_in = b.z >= kCubeNear;
        if (a_in) poly[n++] = a;
        if (a_in != b_in) {
          const double s = (kCubeNear - a.z) / (b.z - a.z);
          poly[n++] = {a.x + s * (b.x - a.x), a.y + s * (b.y - a.y), kCubeNear};
        }
      }
      if (n < 3) continue;
      double px[4], py[4], pw[4];
      for (int k = 0; k < n; ++k) {
        px[k] = (poly[k].x / poly[k].z / kCubeExtent + 1.0) * 0.5 * S;
        py[k] = (poly[k].y / poly[k].z / kCubeExtent + 1.0) * 0.5 * S;
        pw[k] = 1.0 / poly[k].z;
      }
      for (int k = 1; k + 1 < n; ++k) {
        const double sx[3] = {px[0], px[k], px[k + 1]}, sy[3] = {py[0], py[k], py[k + 1]},
                     w[3] = {pw[0], pw[k], pw[k + 1]};
        RasterTriangle(sx, sy, w, true, S, &f.depth);
      }
    }
    map->BuildOccupancy(&f);
    map->faces_.push_back(std::move(f));
  }
  return map;
}

void ShadowMap::BuildOccupancy(Face* f) const {
  const int S = size_, B = blocks_;
  f->occupied.assign(static_cast<size_t>(B) * B, 0);
  for (int j = 0; j < S; ++j) {
    for (int i = 0; i < S; ++i) {
      if (!std::isfinite(f->depth[static_cast<size_t>(j) * S + i])) continue;
      // The texel belongs to its block and, within one texel of a block
      // border, to the neighbouring block's border ring.
      const int bi0 = std::max(0, (i - 1) / kBlock), bi1 = std::min(B - 1, (i + 1) / kBlock);
      const int bj0 = std::max(0, (j - 1) / kBlock), bj1 = std::min(B - 1, (j + 1) / kBlock);
      for (int bj = bj0; bj <= bj1; ++bj)
        for (int bi = bi0; bi <= bi1; ++bi) f->occupied[static_cast<size_t>(bj) * B + bi] = 1;
    }
  }
}

float ShadowMap::Tap(const Face& f, float u, float v, float z, float bias) const {
  const float uc = u - 0.5f, vc = v - 0.5f;
  const float fu0 = std::floor(uc), fv0 = std::floor(vc);
  const float a = uc - fu0, b = vc - fv0;
  const float zb = z - bias;
  if (fu0 >= 0.0f && fv0 >= 0.0f && fu0 < static_cast<float>(size_ - 1) &&
      fv0 < static_cast<float>(size_ - 1)) {
    // Common case: all four texels on the map; nothing to read where no
    // caster is near.
    const int i0 = static_cast<int>(fu0), j0 = static_cast<int>(fv0);
    if (!f.occupied[static_cast<size_t>(j0 / kBlock) * blocks_ + i0 / kBlock]) return 1.0f;
    const float* d = &f.depth[static_cast<size_t>(fv0) * size_ + static_cast<size_t>(fu0)];
    const float l00 = zb <= d[0] ? 1.0f : 0.0f, l10 = zb <= d[1] ? 1.0f : 0.0f;
    const float l01 = zb <= d[size_] ? 1.0f : 0.0f, l11 = zb <= d[size_ + 1] ? 1.0f : 0.0f;
    return (1 - b) * ((1 - a) * l00 + a * l10) + b * ((1 - a) * l01 + a * l11);
  }
  if (!(std::abs(fu0) < 1e8f && std::abs(fv0) < 1e8f)) return 1.0f;  // far off the map / NaN
  const int i0 = static_cast<int>(fu0), j0 = static_cast<int>(fv0);
  auto lit = [&](int i, int j) -> float {
    if (i < 0 || j < 0 || i >= size_ || j >= size_) return 1.0f;
    return zb <= f.depth[static_cast<size_t>(j) * size_ + i] ? 1.0f : 0.0f;
  };
  return (1 - b) * ((1 - a) * lit(i0, j0) + a * lit(i0 + 1, j0)) +
         b * ((1 - a) * lit(i0, j0 + 1) + a * lit(i0 + 1, j0 + 1));
}

float ShadowMap::Visibility(const float p[3], const float n[3]) const {
  static constexpr float kTaps[4][2] = {
      {0.924f, 0.383f}, {-0.383f, 0.924f}, {-0.924f, -0.383f}, {0.383f, -0.924f}};
  if (type_ == Light::Type::kDirectional) {
    const Face& f = faces_[0];
    const float off = texel_m_;  // normal offset: one texel
    float q[3];
    for (int r = 0; r < 3; ++r) {
      q[r] = 0.0f;
      for (int a = 0; a < 3; ++a) q[r] += f.R[3 * r + a] * (p[a] + off * n[a] - f.origin[a]);
    }
    const float u = q[0] * f.scale, v = q[1] * f.scale, bias = 1.5f * texel_m_;
    if (softness_ <= 0.0f) return Tap(f, u, v, q[2], bias);
    float s = 0.0f;
    for (const auto& t : kTaps) s += Tap(f, u + softness_ * t[0], v + softness_ * t[1], q[2], bias);
    return 0.25f * s;
  }
  // Point light: the face of the major axis of p - light.
  const float* L = faces_[0].origin;
  const float d[3] = {p[0] - L[0], p[1] - L[1], p[2] - L[2]};
  const float ax = std::abs(d[0]), ay = std::abs(d[1]), az = std::abs(d[2]);
  int fi;
  if (ax >= ay && ax >= az)
    fi = d[0] >= 0 ? 0 : 1;
  else if (ay >= az)
    fi = d[1] >= 0 ? 2 : 3;
  else
    fi = d[2] >= 0 ? 4 : 5;
  const Face& f = faces_[fi];
  const float major = std::max({ax, ay, az});
  if (!(major > kCubeNear)) return 1.0f;
  // A texel at distance z is 2 z kCubeExtent / size wide.
  const float texel = 2.0f * major * kCubeExtent / static_cast<float>(size_);
  float q[3];
  for (int r = 0; r < 3; ++r) {
    q[r] = 0.0f;
    for (int a = 0; a < 3; ++a) q[r] += f.R[3 * r + a] * (d[a] + texel * n[a]);
  }
  if (!(q[2] > kCubeNear)) return 1.0f;
  const float k = 0.5f * static_cast<float>(size_) / kCubeExtent;
  const float u = (q[0] / q[2]) * k + 0.5f * size_, v = (q[1] / q[2]) * k + 0.5f * size_;
  const float bias = 1.5f * texel;
  if (softness_ <= 0.0f) return Tap(f, u, v, q[2], bias);
  float s = 0.0f;
  for (const auto& t : kTaps) s += Tap(f, u + softness_ * t[0], v + softness_ * t[1], q[2], bias);
  return 0.25f * s;
}

int64_t ShadowMap::covered_texels() const {
  int64_t n = 0;
  for (const Face& f : faces_)
    for (float d : f.depth) n += std::isfinite(d) ? 1 : 0;
  return n;
}

}  // namespace nerfvins::mesh
