// map.yaml of a map folder (docs/MAP_FORMAT.md), written by `nerfvins-map
// build` and read by `nerfvins-map render / info`:
//
//   format: nerfvins-map
//   version: 1
//   name: <map id>
//   renderer: {name: <plugin>, version: "<plugin version>"}
//   model_file: <relative path>        # only when the renderer names one
//   model_sha256: <hex>                # SHA-256 of model_file
//   frame: {convention: "...", scale: 1.0}
//   keyframes: {count: N, source: gt | <pose file>, dataset: <path>}
//   build: {...}                       # the renderer's build_map metrics + the tool's
//
// The renderer's metrics YAML (build_map) is a mapping; its `model_file` key
// (a path relative to the map folder) becomes the top-level model_file and
// is checksummed, its `renderer` key is dropped (map.yaml names the plugin
// already), everything else goes under build.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>

#include "nerfvins/sdk/status.h"

namespace nerfvins::map {

inline constexpr const char* kMapFormat = "nerfvins-map";
inline constexpr int kMapVersion = 1;
inline constexpr const char* kFrameConvention = "map = world of the mapping run; z up; metres";

struct MapYaml {
  std::string name;
  std::string renderer_name;
  std::string renderer_version;
  std::string model_file;    ///< "" = none
  std::string model_sha256;  ///< "" = none
  std::string frame_convention = kFrameConvention;
  double frame_scale = 1.0;
  int keyframe_count = 0;
  std::string keyframe_source;
  std::string keyframe_dataset;
  YAML::Node build = YAML::Node(YAML::NodeType::Map);
};

Status WriteMapYaml(const std::string& path, const MapYaml& map);

/// Reads and checks map.yaml (format, version, required keys; unknown keys
/// are errors naming the key path). `build` is taken as is.
Result<MapYaml> ReadMapYaml(const std::string& path);

/// Merges a renderer's build_map metrics into *map (see the file comment).
/// model_file must be relative, stay inside map_dir and name an existing
/// file; its SHA-256 is computed. INVALID_ARGUMENT / NOT_FOUND otherwise.
Status MergeBuildMetrics(const std::string& metrics_yaml, const std::string& map_dir, MapYaml* map);

}  // namespace nerfvins::map
