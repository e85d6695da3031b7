// Options of the mesh renderer plugin (the YAML of create / configure /
// build_map). Keys map 1:1 onto the fields; unknown keys are errors.
#pragma once

#include <string>

#include "nerfvins/sdk/status.h"
#include "plugins/renderer_mesh/texture.h"

namespace nerfvins::mesh {

struct MeshRendererOptions {
  /// Rendering threads (the calling thread included). 0 = the hardware
  /// concurrency. Range [0, 256].
  int threads = 0;
  /// A scene folder to load directly (<scene_dir>/scene.yaml), as the
  /// simulator does. "" = none (use load_map). Relative to the working directory.
  std::string scene_dir;
  /// Near clipping plane, metres along the camera z axis. Range (0, 100].
  double near_m = 0.01;
  /// Texture filter: "trilinear" (mipmapped, default), "bilinear" (level 0
  /// only) or "nearest".
  TextureFilter texture_filter = TextureFilter::kTrilinear;
  /// Added to the mip level, in levels; negative = sharper. Range [-4, 4].
  double lod_bias = 0.0;

  /// Names the key and the rule broken.
  Status Validate() const;
  /// The thread count to use (resolves threads = 0).
  int ResolvedThreads() const;
};

/// Applies the keys present in `yaml` on top of `*options` (validated; on
/// error *options is unchanged). Sets *scene_dir_given when the document has
/// a scene_dir key.
Status ApplyOptionsYaml(const std::string& yaml, MeshRendererOptions* options,
                        bool* scene_dir_given = nullptr);

}  // namespace nerfvins::mesh
