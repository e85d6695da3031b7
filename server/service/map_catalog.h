// The maps a server offers: the folders of `maps.dir` that hold a map.yaml
// (docs/MAP_FORMAT.md). A map's id is map.yaml `name`, or the folder name
// when `name` is absent; its renderer is map.yaml `renderer.name` unless the
// server config overrides it per map id (maps.overrides.<id>.renderer).
//
// The folder is scanned on every call, so maps added or removed while the
// server runs are seen at the next ListMaps / SessionOpen. A folder whose
// map.yaml is unreadable is skipped and reported in `problems`.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/service/server_options.h"

namespace nerfvins::service {

struct MapEntry {
  std::string id;
  std::string dir;               ///< absolute folder
  std::string renderer;          ///< plugin short name (override applied)
  std::string renderer_version;  ///< map.yaml renderer.version ("" if absent)
  std::string descriptor;        ///< descriptor plugin (override or the server default)
  int num_keyframes = 0;         ///< map.yaml keyframes.count (0 if absent)
  std::string description;       ///< map.yaml description, else frame.convention
  double scale = 1.0;            ///< map.yaml frame.scale (metres per map unit)
};

/// Reads one map folder's map.yaml. Errors name the file and key.
Result<MapEntry> ReadMapEntry(const std::string& map_dir);

struct MapScan {
  std::vector<MapEntry> maps;         ///< sorted by id
  std::vector<std::string> problems;  ///< skipped folders, duplicate ids
};

class MapCatalog {
 public:
  explicit MapCatalog(MapOptions options, std::string default_descriptor)
      : options_(std::move(options)), default_descriptor_(std::move(default_descriptor)) {}

  /// Scans maps.dir (an empty dir option gives no maps).
  MapScan Scan() const;
  /// NOT_FOUND naming the id and the maps directory (and the ids on offer).
  Result<MapEntry> Find(const std::string& id) const;

 private:
  MapOptions options_;
  std::string default_descriptor_;
};

}  // namespace nerfvins::service
