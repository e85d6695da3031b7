#include "plugins/renderer_mesh/scene.h"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <map>
#include <set>

#include "plugins/renderer_mesh/obj_loader.h"

namespace fs = std::filesystem;

namespace nerfvins::mesh {

namespace {

constexpr const char* kFormat = "nerfvins-mesh-scene";

/// Key-path aware accessors; each throws nothing and reports via Status.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  Status Error(const std::string& path, const std::string& what) const {
    return InvalidArgumentError(file_ + ": " + path + ": " + what);
  }

  Status CheckKeys(const YAML::Node& map, const std::string& path,
                   const std::set<std::string>& allowed) const {
    if (!map.IsMap()) return Error(path.empty() ? "(top level)" : path, "must be a mapping");
    for (const auto& kv : map) {
      const std::string key = kv.first.Scalar();
      if (!allowed.count(key)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        return Error(Join(path, key), "unknown key (allowed: " + list + ")");
      }
    }
    return Status::Ok();
  }

  static std::string Join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }

  Result<double> Double(const YAML::Node& n, const std::string& path) const {
    double v = 0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v))
      return Error(path, "must be a finite number");
    return v;
  }

  Result<std::string> String(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) return Error(path, "must be a string");
    return n.Scalar();
  }

  template <int N>
  Result<std::array<double, N>> Vector(const YAML::Node& n, const std::string& path) const {
    if (!n.IsSequence() || n.size() != N)
      return Error(path, "must be a list of " + std::to_string(N) + " numbers");
    std::array<double, N> a{};
    for (int i = 0; i < N; ++i) {
      NV_ASSIGN_OR_RETURN(a[i], Double(n[i], path + "[" + std::to_string(i) + "]"));
    }
    return a;
  }

  Result<bool> Bool(const YAML::Node& n, const std::string& path) const {
    bool v = false;
    if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v))
      return Error(path, "must be true or false");
    return v;
  }

  Result<int> Int(const YAML::Node& n, const std::string& path, int lo, int hi) const {
    int v = 0;
    if (!n.IsScalar() || !YAML::convert<int>::decode(n, v) || v < lo || v > hi)
      return Error(
          path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return v;
  }

  /// A linear RGB intensity: three numbers in [0, 1000].
  Result<std::array<float, 3>> LinearRgb(const YAML::Node& n, const std::string& path) const {
    NV_ASSIGN_OR_RETURN(const auto a, Vector<3>(n, path));
    std::array<float, 3> out{};
    for (int i = 0; i < 3; ++i) {
      if (a[i] < 0 || a[i] > 1000)
        return Error(path + "[" + std::to_string(i) + "]", "must be in [0, 1000] (linear units)");
      out[i] = static_cast<float>(a[i]);
    }
    return out;
  }

  Result<std::array<float, 3>> Rgb(const YAML::Node& n, const std::string& path) const {
    NV_ASSIGN_OR_RETURN(const auto a, Vector<3>(n, path));
    std::array<float, 3> out{};
    for (int i = 0; i < 3; ++i) {
      if (a[i] < 0 || a[i] > 255)
        return Error(path + "[" + std::to_string(i) + "]", "must be in [0, 255]");
      out[i] = static_cast<float>(a[i]);
    }
    return out;
  }

 private:
  std::string file_;
};

Result<SE3d> ReadPose(const Reader& r, const YAML::Node& n, const std::string& path) {
  NV_RETURN_IF_ERROR(r.CheckKeys(n, path, {"q_xyzw", "p"}));
  Quat q = Quat::Identity();
  Vec3 p = Vec3::Zero();
  if (n["q_xyzw"]) {
    NV_ASSIGN_OR_RETURN(const auto a, r.Vector<4>(n["q_xyzw"], path + ".q_xyzw"));
    const double norm = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3]);
    if (std::abs(norm - 1.0) > 1e-3)
      return r.Error(path + ".q_xyzw",
                     "must be a unit quaternion (norm " + std::to_string(norm) + ")");
    q = QuatFromXYZW(a[0], a[1], a[2], a[3]);
  }
  if (n["p"]) {
    NV_ASSIGN_OR_RETURN(const auto a, r.Vector<3>(n["p"], path + ".p"));
    p = Vec3(a[0], a[1], a[2]);
  }
  return SE3d(q, p);
}

/// A path relative to the scene folder that must exist as a regular file.
Result<std::string> SceneFile(const Reader& r, const fs::path& dir, const YAML::Node& n,
                              const std::string& key_path) {
  NV_ASSIGN_OR_RETURN(const std::string rel, r.String(n, key_path));
  if (rel.empty()) return r.Error(key_path, "is empty");
  const fs::path p = fs::path(rel).is_absolute() ? fs::path(rel) : dir / rel;
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return r.Error(key_path, "file '" + p.string() + "' not found");
  return p.string();
}

/// The `lighting` section (SCENE_FORMAT.md): the flat model's ambient,
/// diffuse and direction_to_light, or the lights model's ambient_rgb and lights.
Status ReadLighting(const Reader& r, const YAML::Node& light, Scene* scene) {
  if (!light.IsMap()) return r.Error("lighting", "must be a mapping");
  std::string model = "flat";
  if (light["model"]) {
    NV_ASSIGN_OR_RETURN(model, r.String(light["model"], "lighting.model"));
  }
  if (model == "flat") {
    NV_RETURN_IF_ERROR(
        r.CheckKeys(light, "lighting", {"model", "ambient", "diffuse", "direction_to_light"}));
    scene->shading = ShadingModel::kFlat;
    if (light["ambient"]) {
      NV_ASSIGN_OR_RETURN(scene->ambient, r.Double(light["ambient"], "lighting.ambient"));
      if (scene->ambient < 0 || scene->ambient > 1)
        return r.Error("lighting.ambient", "must be in [0, 1]");
    }
    if (light["diffuse"]) {
      NV_ASSIGN_OR_RETURN(scene->diffuse, r.Double(light["diffuse"], "lighting.diffuse"));
      if (scene->diffuse < 0 || scene->diffuse > 1)
        return r.Error("lighting.diffuse", "must be in [0, 1]");
    }
    if (light["direction_to_light"]) {
      NV_ASSIGN_OR_RETURN(const auto d,
                          r.Vector<3>(light["direction_to_light"], "lighting.direction_to_light"));
      const Vec3 v(d[0], d[1], d[2]);
      if (!(v.norm() > 1e-12)) return r.Error("lighting.direction_to_light", "must be non-zero");
      scene->direction_to_light = v.normalized();
    }
    return Status::Ok();
  }
  if (model != "lights")
    return r.Error("lighting.model", "must be 'flat' or 'lights', got '" + model + "'");
  NV_RETURN_IF_ERROR(r.CheckKeys(light, "lighting", {"model", "ambient_rgb", "lights"}));
  scene->shading = ShadingModel::kLights;
  if (light["ambient_rgb"]) {
    NV_ASSIGN_OR_RETURN(scene->ambient_rgb,
                        r.LinearRgb(light["ambient_rgb"], "lighting.ambient_rgb"));
  }
  const YAML::Node lights = light["lights"];
  if (!lights) return Status::Ok();
  if (!lights.IsSequence()) return r.Error("lighting.lights", "must be a list of lights");
  if (lights.size() > 16) return r.Error("lighting.lights", "at most 16 lights");
  for (size_t i = 0; i < lights.size(); ++i) {
    const std::string lp = "lighting.lights[" + std::to_string(i) + "]";
    const YAML::Node n = lights[i];
    NV_RETURN_IF_ERROR(
        r.CheckKeys(n, lp,
                    {"type", "direction_to_light", "position", "color_rgb", "min_distance_m",
                     "shadows", "shadow_map_size", "shadow_softness_texels"}));
    Light L;
    if (!n["type"]) return r.Error(lp + ".type", "missing (directional or point)");
    NV_ASSIGN_OR_RETURN(const std::string type, r.String(n["type"], lp + ".type"));
    if (type == "directional") {
      L.type = Light::Type::kDirectional;
      if (!n["direction_to_light"]) return r.Error(lp + ".direction_to_light", "missing");
      if (n["position"] || n["min_distance_m"])
        return r.Error(lp, "a directional light has no position / min_distance_m");
      NV_ASSIGN_OR_RETURN(const auto d,
                          r.Vector<3>(n["direction_to_light"], lp + ".direction_to_light"));
      const Vec3 v(d[0], d[1], d[2]);
      if (!(v.norm() > 1e-12)) return r.Error(lp + ".direction_to_light", "must be non-zero");
      L.direction_to_light = v.normalized();
    } else if (type == "point") {
      L.type = Light::Type::kPoint;
      if (!n["position"]) return r.Error(lp + ".position", "missing");
      if (n["direction_to_light"]) return r.Error(lp, "a point light has no direction_to_light");
      NV_ASSIGN_OR_RETURN(const auto p, r.Vector<3>(n["position"], lp + ".position"));
      L.position = Vec3(p[0], p[1], p[2]);
      if (n["min_distance_m"]) {
        NV_ASSIGN_OR_RETURN(L.min_distance_m,
                            r.Double(n["min_distance_m"], lp + ".min_distance_m"));
        if (!(L.min_distance_m >= 0.01 && L.min_distance_m <= 100))
          return r.Error(lp + ".min_distance_m", "must be in [0.01, 100] metres");
      }
    } else {
      return r.Error(lp + ".type", "must be 'directional' or 'point', got '" + type + "'");
    }
    if (n["color_rgb"]) {
      NV_ASSIGN_OR_RETURN(L.color_rgb, r.LinearRgb(n["color_rgb"], lp + ".color_rgb"));
    }
    if (n["shadows"]) {
      NV_ASSIGN_OR_RETURN(L.shadows, r.Bool(n["shadows"], lp + ".shadows"));
    }
    if (n["shadow_map_size"]) {
      NV_ASSIGN_OR_RETURN(L.shadow_map_size,
                          r.Int(n["shadow_map_size"], lp + ".shadow_map_size", 64, 8192));
    }
    if (n["shadow_softness_texels"]) {
      NV_ASSIGN_OR_RETURN(L.softness_texels,
                          r.Double(n["shadow_softness_texels"], lp + ".shadow_softness_texels"));
      if (!(L.softness_texels >= 0 && L.softness_texels <= 16))
        return r.Error(lp + ".shadow_softness_texels", "must be in [0, 16]");
    }
    scene->lights.push_back(L);
  }
  return Status::Ok();
}

/// Builds the shadow map of every light that casts shadows (lights model).
void BuildShadowMaps(Scene* scene) {
  scene->shadow_maps.assign(scene->lights.size(), nullptr);
  if (scene->shading != ShadingModel::kLights || scene->vertices.empty()) return;
  std::vector<std::array<int, 3>> casters;
  for (const Scene::Triangle& t : scene->triangles)
    if (scene->materials[t.material].casts_shadows) casters.push_back(t.v);
  Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
  for (const Vec3& v : scene->vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
  for (size_t i = 0; i < scene->lights.size(); ++i) {
    if (!scene->lights[i].shadows) continue;
    scene->shadow_maps[i] = ShadowMap::Build(scene->lights[i], scene->vertices, casters, lo, hi);
  }
}

}  // namespace

Result<std::shared_ptr<const Scene>> LoadScene(const std::string& scene_dir) {
  std::error_code ec;
  const fs::path dir = fs::absolute(fs::path(scene_dir), ec).lexically_normal();
  const fs::path yaml_path = dir / "scene.yaml";
  if (!fs::is_regular_file(yaml_path, ec))
    return NotFoundError("scene file '" + yaml_path.string() + "' not found");
  YAML::Node root;
  try {
    root = YAML::LoadFile(yaml_path.string());
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(yaml_path.string() + ": invalid YAML: " + e.what());
  }
  const Reader r(yaml_path.string());
  auto scene = std::make_shared<Scene>();
  scene->dir = dir.string();
  try {
    NV_RETURN_IF_ERROR(r.CheckKeys(
        root, "", {"format", "version", "name", "background_rgb", "lighting", "meshes"}));
    if (!root["format"])
      return r.Error("format", "missing (must be '" + std::string(kFormat) + "')");
    NV_ASSIGN_OR_RETURN(const std::string format, r.String(root["format"], "format"));
    if (format != kFormat)
      return r.Error("format", "must be '" + std::string(kFormat) + "', got '" + format + "'");
    if (!root["version"]) return r.Error("version", "missing (must be 1)");
    int version = 0;
    if (!root["version"].IsScalar() || !YAML::convert<int>::decode(root["version"], version) ||
        version != 1)
      return r.Error("version", "must be 1 (this renderer reads scene format version 1)");
    if (root["name"]) {
      NV_ASSIGN_OR_RETURN(scene->name, r.String(root["name"], "name"));
    }
    if (root["background_rgb"]) {
      NV_ASSIGN_OR_RETURN(const auto bg, r.Rgb(root["background_rgb"], "background_rgb"));
      for (int i = 0; i < 3; ++i)
        scene->background_rgb[i] = static_cast<uint8_t>(std::lround(bg[i]));
    }
    if (const YAML::Node light = root["lighting"]) {
      NV_RETURN_IF_ERROR(ReadLighting(r, light, scene.get()));
    }
    const YAML::Node meshes = root["meshes"];
    if (!meshes) return r.Error("meshes", "missing (a list of meshes)");
    if (!meshes.IsSequence() || meshes.size() == 0)
      return r.Error("meshes", "must be a non-empty list");

    std::map<std::string, std::shared_ptr<const Texture>> textures;
    for (size_t i = 0; i < meshes.size(); ++i) {
      const std::string mp = "meshes[" + std::to_string(i) + "]";
      const YAML::Node m = meshes[i];
      NV_RETURN_IF_ERROR(r.CheckKeys(m, mp,
                                     {"name", "obj", "texture", "texture_wrap", "color_rgb",
                                      "T_world_mesh", "casts_shadows"}));
      Material mat;
      mat.mesh_name = mp;
      if (m["name"]) {
        NV_ASSIGN_OR_RETURN(mat.mesh_name, r.String(m["name"], mp + ".name"));
      }
      if (!m["obj"]) return r.Error(mp + ".obj", "missing");
      NV_ASSIGN_OR_RETURN(const std::string obj_path, SceneFile(r, dir, m["obj"], mp + ".obj"));
      if (m["texture"] && m["color_rgb"])
        return r.Error(mp, "has both 'texture' and 'color_rgb' (use one)");
      if (!m["texture"] && !m["color_rgb"])
        return r.Error(mp, "needs 'texture' (an image file) or 'color_rgb' (a flat colour)");
      if (m["texture"]) {
        NV_ASSIGN_OR_RETURN(const std::string tex_path,
                            SceneFile(r, dir, m["texture"], mp + ".texture"));
        auto it = textures.find(tex_path);
        if (it == textures.end()) {
          Result<std::shared_ptr<const Texture>> t = Texture::Load(tex_path);
          if (!t.ok()) return r.Error(mp + ".texture", t.status().message());
          it = textures.emplace(tex_path, *t).first;
        }
        mat.texture = it->second;
      } else {
        NV_ASSIGN_OR_RETURN(mat.color_rgb, r.Rgb(m["color_rgb"], mp + ".color_rgb"));
      }
      if (m["texture_wrap"]) {
        NV_ASSIGN_OR_RETURN(const std::string w, r.String(m["texture_wrap"], mp + ".texture_wrap"));
        Result<TextureWrap> wrap = ParseTextureWrap(w);
        if (!wrap.ok()) return r.Error(mp + ".texture_wrap", wrap.status().message());
        mat.wrap = *wrap;
      }
      if (m["casts_shadows"]) {
        if (scene->shading != ShadingModel::kLights)
          return r.Error(mp + ".casts_shadows", "only applies to lighting.model: lights");
        NV_ASSIGN_OR_RETURN(mat.casts_shadows, r.Bool(m["casts_shadows"], mp + ".casts_shadows"));
      }
      SE3d T_world_mesh;
      if (m["T_world_mesh"]) {
        NV_ASSIGN_OR_RETURN(T_world_mesh, ReadPose(r, m["T_world_mesh"], mp + ".T_world_mesh"));
      }

      Result<ObjMesh> obj = LoadObj(obj_path);
      if (!obj.ok())
        return Status(obj.status().code(), r.Error(mp + ".obj", obj.status().message()).message());
      if (obj->triangles.empty()) return r.Error(mp + ".obj", "'" + obj_path + "' has no faces");

      const int material = static_cast<int>(scene->materials.size());
      const int base = static_cast<int>(scene->vertices.size());
      for (const Vec3& p : obj->positions) scene->vertices.push_back(T_world_mesh * p);
      for (size_t t = 0; t < obj->triangles.size(); ++t) {
        const ObjMesh::Triangle& ot = obj->triangles[t];
        Scene::Triangle tri;
        bool has_uv = true;
        for (int k = 0; k < 3; ++k) {
          tri.v[k] = base + ot.v[k];
          if (ot.vt[k] < 0) {
            has_uv = false;
            tri.uv[2 * k] = tri.uv[2 * k + 1] = 0.0f;
          } else {
            tri.uv[2 * k] = static_cast<float>(obj->texcoords[ot.vt[k]].x());
            tri.uv[2 * k + 1] = static_cast<float>(obj->texcoords[ot.vt[k]].y());
          }
        }
        if (mat.texture && !has_uv)
          return r.Error(mp + ".obj",
                         "'" + obj_path + "' face " + std::to_string(t + 1) +
                             " has no texture coordinates (v/vt) but the mesh is textured");
        const Vec3& a = scene->vertices[tri.v[0]];
        const Vec3& b = scene->vertices[tri.v[1]];
        const Vec3& c = scene->vertices[tri.v[2]];
        const Vec3 n = (b - a).cross(c - a);
        const double len = n.norm();
        if (!(len > 1e-14)) {
          ++scene->num_degenerate_skipped;
          continue;
        }
        tri.material = material;
        tri.shade = static_cast<float>(
            scene->ambient + scene->diffuse * std::abs(n.dot(scene->direction_to_light)) / len);
        for (int a = 0; a < 3; ++a) tri.normal[a] = static_cast<float>(n[a] / len);
        scene->triangles.push_back(tri);
      }
      scene->materials.push_back(std::move(mat));
    }
    scene->num_textures = static_cast<int>(textures.size());
    BuildShadowMaps(scene.get());
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(yaml_path.string() + ": " + e.what());
  }
  return std::shared_ptr<const Scene>(std::move(scene));
}

}  // namespace nerfvins::mesh
