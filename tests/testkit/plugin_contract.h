// Contract test kit for plugins (plugins/sdk/include/nerfvins/plugin_abi.h).
//
// Any renderer or descriptor plugin test calls these to check that its .so
// keeps the C ABI contract. They talk to the library directly (dlopen with
// RTLD_NOW | RTLD_LOCAL, no plugin host in between) and report every broken
// rule as a GoogleTest failure (EXPECT_*/ADD_FAILURE) that names the rule, so
// call them from a TEST body:
//
//   TEST(MyRenderer, KeepsTheAbiContract) {
//     testkit::RendererContractOptions o;
//     o.valid_config_yaml = "scene_dir: " + dir;
//     o.camera = ...; o.pose = ...;
//     testkit::ExpectRendererContract(testkit::PluginDir() + "/libnerfvins_renderer_x.so", "x", o);
//   }
//
// What is checked:
//  Entry point  - exports nerfvins_plugin_v1; entry(NULL) returns non-zero;
//                 fills abi_major == NV_ABI_MAJOR, kind, name, version,
//                 description (non-NULL), exactly the vtable of its kind with
//                 every required function; never writes past the host's
//                 struct_size (a truncated struct_size leaves later bytes
//                 untouched) and leaves struct_size as the host set it.
//  Errors       - last_error(NULL) and last_error(handle) are never NULL;
//                 every failure leaves a non-empty message.
//  create       - fails with a message for each invalid YAML (syntax error,
//                 not a mapping, unknown key), leaving *out_handle NULL; fails
//                 for out_handle == NULL; succeeds for the valid config.
//  configure    - fails with a message for invalid YAML and the instance
//                 stays usable.
//  NULL handle  - configure/load_map/render/detect_describe(NULL, ...) fail
//                 cleanly; destroy(NULL) is a no-op.
//  Renderer     - load_map of a missing folder fails; render with an invalid
//                 camera (zero/negative size, fx <= 0, NaN, unknown model),
//                 an invalid pose or NULL arguments fails cleanly; a valid
//                 render returns plugin-owned buffers sized width*height*3
//                 (and depth when expected, finite >= 0 or NaN), the camera it
//                 rendered with and a unit-quaternion pose; a second render
//                 at another size resizes the outputs; build_map (if
//                 exported) rejects NULL arguments.
//  Descriptor   - detect_describe rejects invalid images and masks; on a
//                 textured image (gray and RGB) returns > 0 keypoints inside
//                 the image, consistent descriptor type/norm/size, respects
//                 max_features and the mask.
//  destroy      - two live instances, destroyed in either order.
#pragma once

#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"

namespace nerfvins::testkit {

/// YAML documents every plugin's create() must reject (syntax error, a list
/// instead of a mapping, an unknown key).
std::vector<std::string> DefaultInvalidConfigs();

/// Checks the entry point of the plugin library at `so_path`.
void ExpectEntryPointContract(const std::string& so_path, nv_plugin_kind kind,
                              const std::string& name);

struct RendererContractOptions {
  /// create() must succeed with this (it may load a scene / map itself).
  std::string valid_config_yaml;
  /// create() and configure() must fail with each of these.
  std::vector<std::string> invalid_config_yamls = DefaultInvalidConfigs();
  /// If non-empty, load_map(map_dir) must succeed before rendering.
  std::string map_dir;
  /// A valid camera and pose to render (T_map_render).
  nv_camera camera{};
  nv_pose pose{0, 0, 0, 1, 0, 0, 0};
  /// The renderer must return depth.
  bool expects_depth = false;
  /// The output size must equal the camera's (false for renderers that
  /// return a stored image of their own size).
  bool output_matches_camera = true;
};

/// Checks the renderer contract (includes ExpectEntryPointContract).
void ExpectRendererContract(const std::string& so_path, const std::string& name,
                            const RendererContractOptions& options);

struct DescriptorContractOptions {
  std::string valid_config_yaml;
  std::vector<std::string> invalid_config_yamls = DefaultInvalidConfigs();
  /// Size of the synthetic textured test image.
  int width = 320;
  int height = 240;
};

/// Checks the descriptor contract (includes ExpectEntryPointContract).
void ExpectDescriptorContract(const std::string& so_path, const std::string& name,
                              const DescriptorContractOptions& options);

}  // namespace nerfvins::testkit
