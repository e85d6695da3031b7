#include "plugins/renderer_mesh/test_scene.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <random>
#include <set>

namespace fs = std::filesystem;

namespace nerfvins::mesh::test_scene {

namespace {
/// Shortest text that reads back as exactly `v` (std::to_chars).
std::string N(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}
}  // namespace

Status WriteScene(const std::string& dir, const Spec& spec) {
  std::error_code ec;
  fs::create_directories(fs::path(dir) / "meshes", ec);
  fs::create_directories(fs::path(dir) / "textures", ec);
  if (ec) return InternalError("cannot create scene folders under '" + dir + "': " + ec.message());
  std::ofstream y(fs::path(dir) / "scene.yaml");
  if (!y) return InternalError("cannot write " + dir + "/scene.yaml");
  y << "format: nerfvins-mesh-scene\nversion: 1\nname: " << spec.name << "\n";
  y << "background_rgb: [" << spec.background_rgb[0] << ", " << spec.background_rgb[1] << ", "
    << spec.background_rgb[2] << "]\n";
  y << "lighting:\n  ambient: " << N(spec.ambient) << "\n  diffuse: " << N(spec.diffuse)
    << "\n  direction_to_light: [" << N(spec.direction_to_light.x()) << ", "
    << N(spec.direction_to_light.y()) << ", " << N(spec.direction_to_light.z()) << "]\n";
  y << "meshes:\n";
  std::set<std::string> names;
  for (const Mesh& m : spec.meshes) {
    if (!names.insert(m.name).second) return InvalidArgumentError("duplicate mesh name " + m.name);
    const std::string obj_rel = "meshes/" + m.name + ".obj";
    std::ofstream o(fs::path(dir) / obj_rel);
    if (!o) return InternalError("cannot write " + obj_rel);
    o << "# " << m.name << "\n";
    for (const Vec3& p : m.positions)
      o << "v " << N(p.x()) << " " << N(p.y()) << " " << N(p.z()) << "\n";
    for (const Vec2& t : m.uvs) o << "vt " << N(t.x()) << " " << N(t.y()) << "\n";
    const bool uv = !m.uvs.empty();
    for (const auto& t : m.triangles) {
      o << "f";
      for (int k = 0; k < 3; ++k) {
        o << " " << t[k] + 1;
        if (uv) o << "/" << t[k] + 1;
      }
      o << "\n";
    }
    if (!o) return InternalError("error writing " + obj_rel);
    y << "  - name: " << m.name << "\n    obj: " << obj_rel << "\n";
    if (!m.texture.empty()) {
      const std::string tex_rel = "textures/" + m.name + ".png";
      cv::Mat bgr;
      cv::cvtColor(m.texture, bgr, cv::COLOR_RGB2BGR);
      if (!cv::imwrite((fs::path(dir) / tex_rel).string(), bgr))
        return InternalError("cannot write " + tex_rel);
      y << "    texture: " << tex_rel << "\n";
    } else {
      y << "    color_rgb: [" << m.color_rgb[0] << ", " << m.color_rgb[1] << ", " << m.color_rgb[2]
        << "]\n";
    }
    if (!m.wrap.empty()) y << "    texture_wrap: " << m.wrap << "\n";
    if (m.has_pose) {
      const Quat& q = m.T_world_mesh.q();
      const Vec3& p = m.T_world_mesh.p();
      y << "    T_world_mesh: {q_xyzw: [" << N(q.x()) << ", " << N(q.y()) << ", " << N(q.z())
        << ", " << N(q.w()) << "], p: [" << N(p.x()) << ", " << N(p.y()) << ", " << N(p.z())
        << "]}\n";
    }
  }
  if (!y) return InternalError("error writing " + dir + "/scene.yaml");
  return Status::Ok();
}

Mesh Quad(const std::string& name, const Vec3& origin, const Vec3& edge_u, const Vec3& edge_v,
          int nu, int nv, double repeat_u, double repeat_v) {
  Mesh m;
  m.name = name;
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const double a = static_cast<double>(i) / nu, b = static_cast<double>(j) / nv;
      m.positions.push_back(origin + a * edge_u + b * edge_v);
      m.uvs.emplace_back(a * repeat_u, b * repeat_v);
    }
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const int k = j * (nu + 1) + i;
      m.triangles.push_back({k, k + 1, k + nu + 2});
      m.triangles.push_back({k, k + nu + 2, k + nu + 1});
    }
  return m;
}

Mesh Box(const std::string& name, const Vec3& center, const Vec3& size) {
  Mesh m;
  m.name = name;
  const Vec3 h = 0.5 * size;
  // Six faces: origin, edge_u, edge_v (outward normals).
  const Vec3 c = center;
  const struct {
    Vec3 o, u, v;
  } faces[6] = {
      {c + Vec3(-h.x(), -h.y(), -h.z()), Vec3(size.x(), 0, 0), Vec3(0, 0, size.z())},   // -y
      {c + Vec3(h.x(), h.y(), -h.z()), Vec3(-size.x(), 0, 0), Vec3(0, 0, size.z())},    // +y
      {c + Vec3(h.x(), -h.y(), -h.z()), Vec3(0, size.y(), 0), Vec3(0, 0, size.z())},    // +x
      {c + Vec3(-h.x(), h.y(), -h.z()), Vec3(0, -size.y(), 0), Vec3(0, 0, size.z())},   // -x
      {c + Vec3(-h.x(), -h.y(), h.z()), Vec3(size.x(), 0, 0), Vec3(0, size.y(), 0)},    // +z
      {c + Vec3(-h.x(), h.y(), -h.z()), Vec3(size.x(), 0, 0), Vec3(0, -size.y(), 0)}};  // -z
  for (const auto& f : faces) {
    const int k = static_cast<int>(m.positions.size());
    m.positions.push_back(f.o);
    m.positions.push_back(f.o + f.u);
    m.positions.push_back(f.o + f.u + f.v);
    m.positions.push_back(f.o + f.v);
    m.uvs.emplace_back(0, 0);
    m.uvs.emplace_back(1, 0);
    m.uvs.emplace_back(1, 1);
    m.uvs.emplace_back(0, 1);
    m.triangles.push_back({k, k + 1, k + 2});
    m.triangles.push_back({k, k + 2, k + 3});
  }
  return m;
}

Mesh Cylinder(const std::string& name, const Vec3& base, double radius, double height, int segments,
              int rings) {
  Mesh m;
  m.name = name;
  for (int r = 0; r <= rings; ++r)
    for (int s = 0; s <= segments; ++s) {
      const double a = 2.0 * M_PI * s / segments;
      m.positions.push_back(base +
                            Vec3(radius * std::cos(a), radius * std::sin(a), height * r / rings));
      m.uvs.emplace_back(static_cast<double>(s) / segments, static_cast<double>(r) / rings);
    }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int k = r * (segments + 1) + s;
      m.triangles.push_back({k, k + 1, k + segments + 2});
      m.triangles.push_back({k, k + segments + 2, k + segments + 1});
    }
  for (int cap = 0; cap < 2; ++cap) {
    const int centre = static_cast<int>(m.positions.size());
    m.positions.push_back(base + Vec3(0, 0, cap * height));
    m.uvs.emplace_back(0.5, 0.5);
    const int ring0 = static_cast<int>(m.positions.size());
    for (int s = 0; s < segments; ++s) {
      const double a = 2.0 * M_PI * s / segments;
      m.positions.push_back(base + Vec3(radius * std::cos(a), radius * std::sin(a), cap * height));
      m.uvs.emplace_back(0.5 + 0.5 * std::cos(a), 0.5 + 0.5 * std::sin(a));
    }
    for (int s = 0; s < segments; ++s)
      m.triangles.push_back({centre, ring0 + s, ring0 + (s + 1) % segments});
  }
  return m;
}

Mesh Sphere(const std::string& name, const Vec3& center, double radius, int segments, int rings) {
  Mesh m;
  m.name = name;
  for (int r = 0; r <= rings; ++r) {
    const double th = M_PI * r / rings;
    for (int s = 0; s <= segments; ++s) {
      const double ph = 2.0 * M_PI * s / segments;
      m.positions.push_back(center + radius * Vec3(std::sin(th) * std::cos(ph),
                                                   std::sin(th) * std::sin(ph), std::cos(th)));
      m.uvs.emplace_back(static_cast<double>(s) / segments, 1.0 - static_cast<double>(r) / rings);
    }
  }
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < segments; ++s) {
      const int k = r * (segments + 1) + s;
      if (r > 0) m.triangles.push_back({k, k + segments + 1, k + 1});
      if (r + 1 < rings) m.triangles.push_back({k + 1, k + segments + 1, k + segments + 2});
    }
  return m;
}

cv::Mat NoiseTexture(int w, int h, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> col(30, 230), px(0, std::max(w, h));
  std::uniform_int_distribution<int> rad(3, std::max(4, std::min(w, h) / 10));
  cv::Mat t(h, w, CV_8UC3, cv::Scalar(col(rng), col(rng), col(rng)));
  const int blobs = std::max(20, w * h / 600);
  for (int i = 0; i < blobs; ++i) {
    const cv::Scalar c(col(rng), col(rng), col(rng));
    const cv::Point p(px(rng) % w, px(rng) % h);
    if (i % 3 == 0) {
      cv::rectangle(t, p, p + cv::Point(rad(rng), rad(rng)), c, cv::FILLED);
    } else {
      cv::circle(t, p, rad(rng), c, cv::FILLED, cv::LINE_AA);
    }
  }
  cv::Mat noise(h, w, CV_8UC3);
  cv::RNG cvrng(seed);
  cvrng.fill(noise, cv::RNG::UNIFORM, 0, 24);
  cv::add(t, noise, t);
  return t;
}

cv::Mat CheckerTexture(int w, int h, int cell) {
  cv::Mat t(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const uint8_t v = ((x / cell + y / cell) % 2) ? 255 : 0;
      t.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
    }
  return t;
}

Spec ArTableLikeScene() {
  Spec s;
  s.name = "ar_table_like";
  s.background_rgb = {0, 0, 0};
  s.ambient = 0.45;
  s.diffuse = 0.55;
  s.direction_to_light = Vec3(0.3, -0.4, 1.0);
  const double W = 6.0, L = 6.0, H = 2.8;  // room
  uint32_t seed = 7;
  auto tex = [&](int w, int h) { return NoiseTexture(w, h, seed++); };

  Mesh floor = Quad("floor", Vec3(-W / 2, -L / 2, 0), Vec3(W, 0, 0), Vec3(0, L, 0), 24, 24, 6, 6);
  floor.texture = tex(512, 512);
  s.meshes.push_back(floor);
  Mesh ceiling = Quad("ceiling", Vec3(-W / 2, L / 2, H), Vec3(W, 0, 0), Vec3(0, -L, 0), 8, 8, 3, 3);
  ceiling.texture = tex(256, 256);
  s.meshes.push_back(ceiling);
  const Vec3 corners[4] = {Vec3(-W / 2, -L / 2, 0), Vec3(W / 2, -L / 2, 0), Vec3(W / 2, L / 2, 0),
                           Vec3(-W / 2, L / 2, 0)};
  for (int i = 0; i < 4; ++i) {
    const Vec3 a = corners[i], b = corners[(i + 1) % 4];
    Mesh wall = Quad("wall" + std::to_string(i), a, b - a, Vec3(0, 0, H), 16, 8, 4, 2);
    wall.texture = tex(512, 256);
    s.meshes.push_back(wall);
    // A poster on each wall, 2 cm in front of it.
    const Vec3 inward = Vec3(0, 0, 1).cross(b - a).normalized();
    const Vec3 dir = (b - a).normalized();
    Mesh poster =
        Quad("poster" + std::to_string(i), a + 0.35 * (b - a) + Vec3(0, 0, 1.0) + 0.02 * inward,
             1.2 * dir, Vec3(0, 0, 0.9), 2, 2);
    poster.texture = tex(512, 384);
    poster.wrap = "clamp";
    s.meshes.push_back(poster);
  }
  // Table: top + legs.
  Mesh top = Box("table_top", Vec3(0, 0, 0.73), Vec3(1.6, 0.9, 0.04));
  top.texture = tex(512, 256);
  s.meshes.push_back(top);
  for (int i = 0; i < 4; ++i) {
    const double sx = (i & 1) ? 0.72 : -0.72, sy = (i & 2) ? 0.38 : -0.38;
    Mesh leg = Cylinder("leg" + std::to_string(i), Vec3(sx, sy, 0), 0.03, 0.71, 16, 4);
    leg.texture = tex(64, 128);
    s.meshes.push_back(leg);
  }
  // Objects on the table and on the floor.
  for (int i = 0; i < 6; ++i) {
    const double a = i * M_PI / 3.0;
    Mesh box = Box("box" + std::to_string(i), Vec3(0.5 * std::cos(a), 0.25 * std::sin(a), 0.80),
                   Vec3(0.12, 0.09, 0.10));
    box.texture = tex(128, 128);
    s.meshes.push_back(box);
  }
  for (int i = 0; i < 3; ++i) {
    Mesh can =
        Cylinder("can" + std::to_string(i), Vec3(-0.4 + 0.4 * i, 0.05, 0.75), 0.04, 0.14, 32, 6);
    can.texture = tex(256, 128);
    s.meshes.push_back(can);
  }
  for (int i = 0; i < 3; ++i) {
    Mesh ball = Sphere("ball" + std::to_string(i), Vec3(-0.6 + 0.6 * i, -0.25, 0.80), 0.05, 32, 16);
    ball.texture = tex(256, 128);
    s.meshes.push_back(ball);
  }
  for (int i = 0; i < 4; ++i) {
    Mesh crate = Box("crate" + std::to_string(i),
                     Vec3((i & 1 ? 1.9 : -1.9), (i & 2 ? 1.9 : -1.9), 0.25), Vec3(0.5, 0.5, 0.5));
    crate.texture = tex(256, 256);
    s.meshes.push_back(crate);
  }
  Mesh vase = Sphere("globe", Vec3(2.0, 0.0, 0.4), 0.4, 48, 24);
  vase.texture = tex(512, 256);
  s.meshes.push_back(vase);
  return s;
}

}  // namespace nerfvins::mesh::test_scene
