// Options of the keyframe renderer plugin ("keyframe"): the YAML of create /
// configure / build_map, keys 1:1 onto the fields (unknown keys are errors
// naming the key path, e.g. "keyframe.max_angle_deg must be in (0, 180]").
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_keyframe/keyframe_map.h"

namespace nerfvins::keyframe {

struct KeyframeRendererOptions {
  /// A map folder to load at create/configure (as load_map would); "" = none.
  std::string map_dir;
  /// Selection score weights and eligibility limits (keyframe_map.h), keys
  /// translation_weight [1/m, >= 0], rotation_weight [1/rad, >= 0, not both
  /// 0], max_angle_deg (0, 180], max_distance_m [>= 0, 0 = unlimited].
  SelectionWeights selection;
  /// Decoded keyframe images kept in memory (least recently used dropped),
  /// [1, 100000].
  int cache_size = 16;
  /// Decode (and check) every keyframe image at load_map and keep them all.
  bool preload = false;
  /// Resize filter when the asked camera size differs from the keyframe's:
  /// "auto" (area when shrinking, linear when enlarging), "nearest",
  /// "linear", "cubic", "area".
  std::string interpolation = "auto";

  Status Validate() const;
};

/// Applies the keys present in `yaml` on top of *options (validated;
/// unchanged on error). *map_dir_given is set when the document has map_dir.
Status ApplyOptionsYaml(const std::string& yaml, KeyframeRendererOptions* options,
                        bool* map_dir_given = nullptr);

}  // namespace nerfvins::keyframe
