// The estimator's view of a map renderer. The plugin host adapts renderer
// plugins (plugins/sdk/include/nerfvins/plugin_abi.h) to this interface; the
// estimator itself never sees dlopen or the C ABI.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins {

/// A rendered view of the map.
struct RenderedView {
  cv::Mat rgb;          ///< CV_8UC3 in R,G,B channel order (not OpenCV's BGR)
  cv::Mat depth;        ///< CV_32FC1 z-depth in map metres (0/NaN unknown); empty if none
  SE3d T_map_rendered;  ///< the pose actually rendered (may differ from the asked one)
  Camera camera;        ///< the intrinsics the view was rendered with
};

class Renderer {
 public:
  virtual ~Renderer() = default;
  /// Short plugin name ("mesh", "nerf", "keyframe").
  virtual std::string name() const = 0;
  /// Loads a map folder (map.yaml + the renderer's model).
  virtual Status LoadMap(const std::string& map_dir) = 0;
  /// Renders the map from T_map_render (camera axes as OpenCV) with `camera`.
  /// Not thread-safe: one caller at a time per instance.
  virtual Result<RenderedView> Render(const SE3d& T_map_render, const Camera& camera) = 0;
};

}  // namespace nerfvins
