// The maps a server offers: the folders of `maps.dir` that hold a map.yaml
// (docs/MAP_FORMAT.md). A map's id is map.yaml `name`, or the folder name
// when `name` is absent; its renderer is map.yaml `renderer.name` unless the
// server config overrides it per map id (maps.overrides.<id>.renderer).
//
// The folder is scanned on every call, so maps added or removed while the
// server runs are seen at the next ListMaps / SessionOpen. A folder whose
// map.yaml is unreadable is skipped and reported in `problems`. map.yaml is
// read by the SDK's map folder library (nerfvins/sdk/map_folder.h), the same
// reader as the map tool's and the renderers': unknown keys and unsupported
// versions give the same message everywhere.
//
// Find (a session opening a map) also verifies the model file against
// map.yaml's model_sha256, once per (file, size, modification time) for the
// catalog's lifetime: sessions on one map hash its model once, and a modified
// or corrupt model is refused (DATA_LOSS naming the file and both digests).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/sdk/map_folder.h"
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
  map::MapYaml yaml;             ///< the whole map.yaml as read
};

/// Reads one map folder's map.yaml (map::ReadMapYaml). Errors name the file
/// and key.
Result<MapEntry> ReadMapEntry(const std::string& map_dir);

struct MapScan {
  std::vector<MapEntry> maps;         ///< sorted by id
  std::vector<std::string> problems;  ///< skipped folders, duplicate ids
};

class MapCatalog {
 public:
  /// `list_ids_in_errors`: Find's NOT_FOUND lists the ids on offer (a
  /// server with auth on: every caller is authenticated). Messages never
  /// name the maps directory.
  explicit MapCatalog(MapOptions options, std::string default_descriptor,
                      bool list_ids_in_errors = false)
      : options_(std::move(options)),
        default_descriptor_(std::move(default_descriptor)),
        list_ids_in_errors_(list_ids_in_errors),
        checksums_(std::make_unique<map::ModelChecksumCache>()) {}

  /// Scans maps.dir (an empty dir option gives no maps). Reads map.yaml only
  /// (no model is hashed).
  MapScan Scan() const;
  /// The map with this id, its model verified against map.yaml's
  /// model_sha256 (see the file comment). NOT_FOUND naming the id (escaped and
  /// capped, text.h), and the ids on offer where list_ids_in_errors; an id
  /// that is not a valid map id (at most 128 characters of [A-Za-z0-9_.-]) is
  /// NOT_FOUND without a scan. DATA_LOSS for a model that does not match its
  /// checksum; NOT_FOUND for a missing model file.
  Result<MapEntry> Find(const std::string& id) const;

  /// The catalog's checksum cache (how many model files it hashed: tests, logs).
  const map::ModelChecksumCache& checksums() const { return *checksums_; }

 private:
  MapOptions options_;
  std::string default_descriptor_;
  bool list_ids_in_errors_ = false;
  std::unique_ptr<map::ModelChecksumCache> checksums_;  // thread-safe
};

}  // namespace nerfvins::service
