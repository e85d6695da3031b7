// map.yaml of a map folder: WriteMapYaml, ReadMapYaml, MergeBuildMetrics
// (nerfvins/sdk/map_folder.h).
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "nerfvins/sdk/map_folder.h"
#include "nerfvins/sdk/sha256.h"
#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::map {

namespace fs = std::filesystem;

namespace {

/// `status` with "<path>: " in front (OK stays OK).
Status InFile(const Status& status, const std::string& path) {
  return status.ok() ? status : status.WithContext(path);
}

}  // namespace

Result<std::string> CheckRelativeModelPath(const std::string& model_file, const std::string& what) {
  const fs::path rel(model_file);
  if (rel.empty() || rel.is_absolute())
    return InvalidArgumentError(what + ": '" + model_file +
                                "' must be a path relative to the map folder");
  const fs::path norm = rel.lexically_normal();
  if (norm.empty() || *norm.begin() == ".." || norm == ".")
    return InvalidArgumentError(what + ": '" + model_file + "' leaves the map folder");
  return norm.generic_string();
}

Status WriteMapYaml(const std::string& path, const MapYaml& m) {
  YAML::Emitter e;
  e.SetDoublePrecision(15);  // decimal values (scale) print as written
  e << YAML::BeginMap;
  e << YAML::Key << "format" << YAML::Value << kMapFormat;
  e << YAML::Key << "version" << YAML::Value << kMapVersion;
  e << YAML::Key << "name" << YAML::Value << m.name;
  if (!m.description.empty())
    e << YAML::Key << "description" << YAML::Value << YAML::DoubleQuoted << m.description;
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
  if (!e.good()) return InternalError(path + ": YAML emitter error: " + e.GetLastError());
  std::ofstream out(path);
  if (!out) return InternalError("cannot write '" + path + "'");
  out << e.c_str() << "\n";
  if (!out) return InternalError("write error on '" + path + "'");
  return Status::Ok();
}

Result<MapYaml> ReadMapYaml(const std::string& path) {
  NV_ASSIGN_OR_RETURN(YAML::Node root, YamlReader::ParseFile(path));
  auto invalid = [&](const std::string& key, const std::string& problem) {
    return InvalidArgumentError(path + ": " + key + ": " + problem);
  };
  if (!root.IsMap())
    return InvalidArgumentError(path + ": expected a mapping (a map.yaml, see docs/MAP_FORMAT.md)");
  YamlReader r(root, "");

  // What the file is comes first: a newer version may well have other keys.
  std::string format = kMapFormat;
  NV_RETURN_IF_ERROR(InFile(r.Get("format", &format), path));
  if (format != kMapFormat)
    return invalid("format", "expected '" + std::string(kMapFormat) + "', got '" + format + "'");
  int version = kMapVersion;
  NV_RETURN_IF_ERROR(InFile(r.Get("version", &version), path));
  if (version != kMapVersion)
    return invalid("version", std::to_string(version) +
                                  " is not supported (this build reads map.yaml version " +
                                  std::to_string(kMapVersion) + ")");

  MapYaml m;
  NV_RETURN_IF_ERROR(InFile(r.Get("name", &m.name), path));
  NV_RETURN_IF_ERROR(InFile(r.Get("description", &m.description), path));
  YamlReader renderer;
  NV_RETURN_IF_ERROR(InFile(r.Child("renderer", &renderer), path));
  NV_RETURN_IF_ERROR(InFile(renderer.Get("name", &m.renderer_name), path));
  NV_RETURN_IF_ERROR(InFile(renderer.Get("version", &m.renderer_version), path));
  NV_RETURN_IF_ERROR(InFile(renderer.Finish(), path));
  if (m.renderer_name.empty())
    return invalid("renderer.name", "missing (the renderer plugin that serves this map)");

  NV_RETURN_IF_ERROR(InFile(r.Get("model_file", &m.model_file), path));
  if (!m.model_file.empty()) {
    NV_ASSIGN_OR_RETURN(m.model_file, CheckRelativeModelPath(m.model_file, path + ": model_file"));
  }
  NV_RETURN_IF_ERROR(InFile(r.Get("model_sha256", &m.model_sha256), path));
  if (!m.model_sha256.empty()) {
    for (char& c : m.model_sha256)
      c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (m.model_sha256.size() != 64 ||
        m.model_sha256.find_first_not_of("0123456789abcdef") != std::string::npos)
      return invalid("model_sha256",
                     "expected 64 hexadecimal digits (a SHA-256), got '" + m.model_sha256 + "'");
    if (m.model_file.empty()) return invalid("model_sha256", "given without model_file");
  }

  YamlReader frame;
  NV_RETURN_IF_ERROR(InFile(r.Child("frame", &frame), path));
  NV_RETURN_IF_ERROR(InFile(frame.Get("convention", &m.frame_convention), path));
  NV_RETURN_IF_ERROR(InFile(frame.Get("scale", &m.frame_scale), path));
  NV_RETURN_IF_ERROR(InFile(frame.Finish(), path));
  if (!(std::isfinite(m.frame_scale) && m.frame_scale > 0.0)) {
    std::ostringstream os;
    os << "must be > 0 (metres per map unit), got " << m.frame_scale;
    return invalid("frame.scale", os.str());
  }

  YamlReader kf;
  NV_RETURN_IF_ERROR(InFile(r.Child("keyframes", &kf), path));
  NV_RETURN_IF_ERROR(InFile(kf.Get("count", &m.keyframe_count), path));
  NV_RETURN_IF_ERROR(InFile(kf.Get("source", &m.keyframe_source), path));
  NV_RETURN_IF_ERROR(InFile(kf.Get("dataset", &m.keyframe_dataset), path));
  NV_RETURN_IF_ERROR(InFile(kf.Finish(), path));
  if (m.keyframe_count < 0)
    return invalid("keyframes.count", "must be >= 0, got " + std::to_string(m.keyframe_count));

  m.build = r.Raw("build");
  if (!m.build.IsDefined() || m.build.IsNull()) m.build = YAML::Node(YAML::NodeType::Map);
  if (!m.build.IsMap()) return invalid("build", "expected a mapping (the build metrics)");
  NV_RETURN_IF_ERROR(InFile(r.Finish(), path));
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
      NV_ASSIGN_OR_RETURN(
          const std::string rel,
          CheckRelativeModelPath(kv.second.Scalar(), "build_map metrics: model_file"));
      const fs::path full = fs::path(map_dir) / rel;
      std::error_code ec;
      if (!fs::is_regular_file(full, ec))
        return NotFoundError("build_map metrics: model_file '" + full.string() +
                             "' does not exist");
      NV_ASSIGN_OR_RETURN(m->model_sha256, Sha256File(full.string()));
      m->model_file = rel;
      continue;
    }
    m->build[key] = kv.second;
  }
  return Status::Ok();
}

}  // namespace nerfvins::map
