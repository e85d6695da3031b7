#include "tools/map/map_yaml.h"

#include <filesystem>
#include <fstream>

#include "nerfvins/sdk/yaml_reader.h"
#include "tools/map/sha256.h"

namespace nerfvins::map {

namespace fs = std::filesystem;

Status WriteMapYaml(const std::string& path, const MapYaml& m) {
  YAML::Emitter e;
  e.SetDoublePrecision(15);  // decimal values (scale) print as written
  e << YAML::BeginMap;
  e << YAML::Key << "format" << YAML::Value << kMapFormat;
  e << YAML::Key << "version" << YAML::Value << kMapVersion;
  e << YAML::Key << "name" << YAML::Value << m.name;
  e << YAML::Key << "renderer" << YAML::Value << YAML::Flow << YAML::BeginMap;
  e << YAML::Key << "name" << YAML::Value << m.renderer_name;
  e << YAML::Key << "version" << YAML::Value << YAML::DoubleQuoted << m.renderer_version;
  e << YAML::EndMap;
  if (!m.model_file.empty()) {
    e << YAML::Key << "model_file" << YAML::Value << m.model_file;
    e << YAML::Key << "model_sha256" << YAML::Value << YAML::DoubleQuoted << m.model_sha256;
  }
  e << YAML::Key << "frame" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "convention" << YAML::Value << YAML::DoubleQuoted << m.frame_convention;
  e << YAML::Key << "scale" << YAML::Value << m.frame_scale;
  e << YAML::EndMap;
  e << YAML::Key << "keyframes" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "count" << YAML::Value << m.keyframe_count;
  e << YAML::Key << "source" << YAML::Value << m.keyframe_source;
  e << YAML::Key << "dataset" << YAML::Value << m.keyframe_dataset;
  e << YAML::EndMap;
  e << YAML::Key << "build" << YAML::Value
    << (m.build.IsDefined() && !m.build.IsNull() ? m.build : YAML::Node(YAML::NodeType::Map));
  e << YAML::EndMap;
  if (!e.good()) return InternalError("map.yaml: YAML emitter error: " + e.GetLastError());
  std::ofstream out(path);
  if (!out) return InternalError("cannot write '" + path + "'");
  out << e.c_str() << "\n";
  if (!out) return InternalError("write error on '" + path + "'");
  return Status::Ok();
}

Result<MapYaml> ReadMapYaml(const std::string& path) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseFile(path));
  if (!root.IsMap()) return InvalidArgumentError(path + ": expected a mapping");
  YamlReader r(root, "");
  std::string format;
  int version = 0;
  NV_RETURN_IF_ERROR(r.Get("format", &format));
  NV_RETURN_IF_ERROR(r.Get("version", &version));
  if (format != kMapFormat)
    return InvalidArgumentError(path + ": format must be '" + kMapFormat + "', got '" + format +
                                "'");
  if (version != kMapVersion)
    return InvalidArgumentError(path + ": version " + std::to_string(version) +
                                " is not supported (this tool reads version " +
                                std::to_string(kMapVersion) + ")");
  MapYaml m;
  NV_RETURN_IF_ERROR(r.Get("name", &m.name));
  YamlReader renderer;
  NV_RETURN_IF_ERROR(r.Child("renderer", &renderer));
  NV_RETURN_IF_ERROR(renderer.Get("name", &m.renderer_name));
  NV_RETURN_IF_ERROR(renderer.Get("version", &m.renderer_version));
  NV_RETURN_IF_ERROR(renderer.Finish());
  if (m.renderer_name.empty()) return InvalidArgumentError(path + ": renderer.name is missing");
  NV_RETURN_IF_ERROR(r.Get("model_file", &m.model_file));
  NV_RETURN_IF_ERROR(r.Get("model_sha256", &m.model_sha256));
  YamlReader frame;
  NV_RETURN_IF_ERROR(r.Child("frame", &frame));
  NV_RETURN_IF_ERROR(frame.Get("convention", &m.frame_convention));
  NV_RETURN_IF_ERROR(frame.Get("scale", &m.frame_scale));
  NV_RETURN_IF_ERROR(frame.Finish());
  YamlReader kf;
  NV_RETURN_IF_ERROR(r.Child("keyframes", &kf));
  NV_RETURN_IF_ERROR(kf.Get("count", &m.keyframe_count));
  NV_RETURN_IF_ERROR(kf.Get("source", &m.keyframe_source));
  NV_RETURN_IF_ERROR(kf.Get("dataset", &m.keyframe_dataset));
  NV_RETURN_IF_ERROR(kf.Finish());
  m.build = r.Raw("build");
  if (!m.build.IsDefined() || m.build.IsNull()) m.build = YAML::Node(YAML::NodeType::Map);
  Status finish = r.Finish();
  if (!finish.ok()) return finish.WithContext(path);
  return m;
}

Status MergeBuildMetrics(const std::string& metrics_yaml, const std::string& map_dir, MapYaml* m) {
  if (metrics_yaml.find_first_not_of(" \t\r\n") == std::string::npos) return Status::Ok();
  YAML::Node node;
  try {
    node = YAML::Load(metrics_yaml);
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(
        std::string("the renderer's build_map metrics are not valid YAML: ") + e.what());
  }
  if (node.IsNull()) return Status::Ok();
  if (!node.IsMap())
    return InvalidArgumentError("the renderer's build_map metrics must be a YAML mapping");
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (key == "renderer") continue;
    if (key == "model_file") {
      if (!kv.second.IsScalar())
        return InvalidArgumentError("build_map metrics: model_file must be a relative path");
      const fs::path rel(kv.second.Scalar());
      if (rel.empty() || rel.is_absolute())
        return InvalidArgumentError("build_map metrics: model_file '" + rel.string() +
                                    "' must be a path relative to the map folder");
      const fs::path norm = rel.lexically_normal();
      if (!norm.empty() && *norm.begin() == "..")
        return InvalidArgumentError("build_map metrics: model_file '" + rel.string() +
                                    "' leaves the map folder");
      const fs::path full = fs::path(map_dir) / norm;
      std::error_code ec;
      if (!fs::is_regular_file(full, ec))
        return NotFoundError("build_map metrics: model_file '" + full.string() +
                             "' does not exist");
      NV_ASSIGN_OR_RETURN(m->model_sha256, Sha256File(full.string()));
      m->model_file = norm.generic_string();
      continue;
    }
    m->build[key] = kv.second;
  }
  return Status::Ok();
}

}  // namespace nerfvins::map
