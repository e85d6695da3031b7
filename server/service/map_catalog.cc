#include "server/service/map_catalog.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <set>

#include "server/service/text.h"

namespace nerfvins::service {
namespace fs = std::filesystem;

Result<MapEntry> ReadMapEntry(const std::string& map_dir) {
  const std::string path = (fs::path(map_dir) / map::kMapYamlFile).string();
  NV_ASSIGN_OR_RETURN(map::MapYaml yaml, map::ReadMapYaml(path));
  MapEntry e;
  e.dir = fs::absolute(fs::path(map_dir)).lexically_normal().string();
  e.id = yaml.name.empty() ? fs::path(e.dir).filename().string() : yaml.name;
  e.renderer = yaml.renderer_name;
  e.renderer_version = yaml.renderer_version;
  e.num_keyframes = yaml.keyframe_count;
  e.description = yaml.description.empty() ? yaml.frame_convention : yaml.description;
  e.scale = yaml.frame_scale;
  e.yaml = std::move(yaml);
  return e;
}

MapScan MapCatalog::Scan() const {
  MapScan scan;
  if (options_.dir.empty()) return scan;
  std::error_code ec;
  if (!fs::is_directory(options_.dir, ec)) {
    scan.problems.push_back("maps.dir '" + options_.dir + "' is not a directory");
    return scan;
  }
  std::vector<fs::path> dirs;
  for (const auto& de : fs::directory_iterator(options_.dir, ec)) {
    if (de.is_directory(ec) && fs::exists(de.path() / "map.yaml", ec)) dirs.push_back(de.path());
  }
  std::sort(dirs.begin(), dirs.end());
  std::map<std::string, std::string> seen;
  for (const fs::path& d : dirs) {
    Result<MapEntry> e = ReadMapEntry(d.string());
    if (!e.ok()) {
      scan.problems.push_back("skipped map folder " + d.string() + ": " + e.status().message());
      continue;
    }
    if (seen.count(e->id)) {
      scan.problems.push_back("skipped map folder " + d.string() + ": map id '" + e->id +
                              "' is already used by " + seen[e->id]);
      continue;
    }
    seen[e->id] = e->dir;
    e->descriptor = default_descriptor_;
    auto ov = options_.overrides.find(e->id);
    if (ov != options_.overrides.end()) {
      if (!ov->second.renderer.empty()) e->renderer = ov->second.renderer;
      if (!ov->second.descriptor.empty()) e->descriptor = ov->second.descriptor;
    }
    scan.maps.push_back(*e);
  }
  std::sort(scan.maps.begin(), scan.maps.end(),
            [](const MapEntry& a, const MapEntry& b) { return a.id < b.id; });
  return scan;
}

Result<MapEntry> MapCatalog::Find(const std::string& id) const {
  const std::string shown = SanitizeText(id);
  if (options_.dir.empty())
    return NotFoundError("unknown map '" + shown + "': this server has no maps");
  bool valid = !id.empty() && id.size() <= 128;
  for (char c : id) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      valid = false;
  }
  if (!valid) return NotFoundError("unknown map '" + shown + "' (not a valid map id)");
  MapScan scan = Scan();
  std::string ids;
  for (const MapEntry& e : scan.maps) {
    if (e.id == id) {
      NV_RETURN_IF_ERROR(map::VerifyModelChecksum(e.dir, e.yaml, checksums_.get())
                             .WithContext("map '" + id + "'"));
      return e;
    }
    ids += (ids.empty() ? "" : ", ") + e.id;
  }
  if (!list_ids_in_errors_) return NotFoundError("unknown map '" + shown + "'");
  return NotFoundError(
      "unknown map '" + shown + "'" +
      (ids.empty() ? std::string(" (no maps on this server)") : " (maps: " + ids + ")"));
}

}  // namespace nerfvins::service
