// The plugin host: finds plugin libraries, loads them with dlopen, checks the
// ABI (plugins/sdk/include/nerfvins/plugin_abi.h) and adapts the plugins to
// the estimator's interfaces (Renderer, DescriptorExtractor).
//
// Typical use (the simulator, the map updater, the server):
//
//   PluginHost host;                                   // default search path
//   auto renderer = host.CreateRenderer("mesh", "scene_dir: /data/scene\n");
//   if (!renderer.ok()) return renderer.status();      // clear, named error
//   auto view = (*renderer)->Render(T_map_render, camera);
//
// Search path, in order (first match wins):
//   1. PluginHostOptions::search_dirs (from config),
//   2. the colon-separated directories of $NERFVINS_PLUGIN_PATH,
//   3. <directory of the running executable>/../lib/nerfvins/plugins
//      (from /proc/self/exe: build/bin -> build/lib/nerfvins/plugins, and
//      <prefix>/bin -> <prefix>/lib/nerfvins/plugins when installed).
// A plugin is found by kind + short name as libnerfvins_<kind>_<name>.so, or
// loaded from an explicit path (any string containing '/'). Either way the
// file name must be libnerfvins_<kind>_<name>.so for the kind and name the
// plugin reports (so a renamed or mislabelled library is refused).
//
// Error categories (Status codes) of loading, so callers and tests can tell
// them apart; every message names the plugin and its path:
//   NOT_FOUND            no such file (the message lists the directories searched)
//   INTERNAL             dlopen failed (the message carries dlerror()), or the
//                        entry point returned non-zero
//   UNIMPLEMENTED        the library has no nerfvins_plugin_v1 symbol, a vtable
//                        function the kind requires is NULL, or an optional
//                        call (build_map) is not provided
//   FAILED_PRECONDITION  ABI mismatch: "plugin ABI 99.0, host ABI 1.0 (...)"
//   INVALID_ARGUMENT     wrong kind, or the reported name does not match the
//                        file name; bad plugin name / options
// Errors a plugin reports (create, render, ...) keep the plugin's own status
// code and message, prefixed with "<kind> plugin '<name>': <call>: ".
//
// Lifetime: a PluginLibrary is shared (std::shared_ptr) by every instance
// created from it, so the library stays mapped while any instance lives.
// PluginHost holds no mutable state: its const methods may be called from
// several threads at once. Each adapter instance is used by one thread at a
// time (the ABI rule); distinct instances may run concurrently.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/sdk/status.h"
#include "server/estimator/interfaces/descriptor.h"
#include "server/estimator/interfaces/renderer.h"

namespace YAML {
class Node;
}

namespace nerfvins {

enum class PluginKind { kRenderer = NV_KIND_RENDERER, kDescriptor = NV_KIND_DESCRIPTOR };

/// "renderer" | "descriptor".
const char* PluginKindName(PluginKind kind);
/// Inverse of PluginKindName.
Result<PluginKind> ParsePluginKind(const std::string& name);

/// The file name of a plugin: "libnerfvins_<kind>_<name>.so".
std::string PluginFileName(PluginKind kind, const std::string& name);

/// Options of the plugin host (config key `plugins`, see ParsePluginHostOptions).
struct PluginHostOptions {
  /// Directories searched first, in this order. Default: none.
  std::vector<std::string> search_dirs;
  /// Then the directories of $NERFVINS_PLUGIN_PATH (colon-separated; empty
  /// entries are skipped). Default: true.
  bool use_env_path = true;
  /// Then <dir of the running executable>/../lib/nerfvins/plugins. Default: true.
  bool use_default_dir = true;
  /// Lowest plugin ABI minor accepted; the major must equal NV_ABI_MAJOR.
  /// Range [0, NV_ABI_MINOR]. Default: NV_ABI_MINOR.
  int required_abi_minor = NV_ABI_MINOR;

  /// Names the field and the rule broken ("plugins.search_dirs[1] is empty").
  Status Validate() const;
};

/// Reads options from a YAML mapping whose keys map 1:1 onto the struct
/// (search_dirs, use_env_path, use_default_dir, required_abi_minor). Unknown
/// keys are errors; every error names `key_path` + the key. Missing keys keep
/// their defaults. The result is validated.
Result<PluginHostOptions> PluginHostOptionsFromYaml(const YAML::Node& node,
                                                    const std::string& key_path = "plugins");
/// The same from a YAML document ("" gives the defaults).
Result<PluginHostOptions> ParsePluginHostOptions(const std::string& yaml_text,
                                                 const std::string& key_path = "plugins");

/// What a plugin says about itself (the entry point's struct) + where it is.
struct PluginInfo {
  std::string name;  ///< short name ("mesh", "orb")
  PluginKind kind = PluginKind::kRenderer;
  std::string version;     ///< the plugin's own version, e.g. "1.0.0"
  uint32_t abi_major = 0;  ///< the ABI the plugin was built against
  uint32_t abi_minor = 0;
  std::string path;  ///< absolute path of the .so
  std::string description;
  bool has_build_map = false;  ///< renderer exports build_map
};

/// A loaded and validated plugin library. Shared by all instances created
/// from it; dlclose()d when the last reference goes.
class PluginLibrary {
 public:
  ~PluginLibrary();
  PluginLibrary(const PluginLibrary&) = delete;
  PluginLibrary& operator=(const PluginLibrary&) = delete;

  const PluginInfo& info() const { return info_; }
  /// The renderer vtable (non-NULL for renderers), else NULL.
  const nv_renderer_vtable_v1* renderer() const { return renderer_; }
  /// The descriptor vtable (non-NULL for descriptors), else NULL.
  const nv_descriptor_vtable_v1* descriptor() const { return descriptor_; }
  /// "renderer plugin 'mesh' (/path/libnerfvins_renderer_mesh.so)".
  std::string Label() const;

 private:
  friend class PluginHost;
  PluginLibrary() = default;
  void* dl_handle_ = nullptr;
  PluginInfo info_;
  const nv_renderer_vtable_v1* renderer_ = nullptr;
  const nv_descriptor_vtable_v1* descriptor_ = nullptr;
};

/// Progress of a long call: fraction in [0, 1] and a one-line message.
/// Return false to ask the plugin to cancel.
using ProgressFn = std::function<bool(double fraction, const std::string& message)>;

/// Input of BuildMap (see nv_build_request).
struct BuildMapRequest {
  std::string map_dir;      ///< the map folder the plugin writes its model into (required)
  std::string dataset_dir;  ///< the mapping dataset (may be empty)
  std::string config_yaml;  ///< plugin-specific options (may be empty)
  ProgressFn progress;      ///< may be empty
};

/// A Renderer over a renderer plugin instance. Outputs are copied into
/// cv::Mat, so a RenderedView outlives the next call.
class PluginRenderer final : public Renderer {
 public:
  /// Creates an instance of `library` configured from `config_yaml`.
  static Result<std::unique_ptr<PluginRenderer>> Create(
      std::shared_ptr<const PluginLibrary> library, const std::string& config_yaml = "");
  ~PluginRenderer() override;
  PluginRenderer(const PluginRenderer&) = delete;
  PluginRenderer& operator=(const PluginRenderer&) = delete;

  std::string name() const override;
  Status LoadMap(const std::string& map_dir) override;
  /// The RenderedView's rgb is CV_8UC3 (R,G,B), depth CV_32FC1 or empty.
  Result<RenderedView> Render(const SE3d& T_map_render, const Camera& camera) override;
  /// Reconfigures the instance (plugin-specific YAML).
  Status Configure(const std::string& config_yaml);

  const PluginInfo& info() const { return library_->info(); }
  const std::shared_ptr<const PluginLibrary>& library() const { return library_; }

 private:
  PluginRenderer(std::shared_ptr<const PluginLibrary> library, void* handle);
  Status PluginError(const char* call, int code) const;
  std::shared_ptr<const PluginLibrary> library_;
  void* handle_ = nullptr;
};

/// A DescriptorExtractor over a descriptor plugin instance. Outputs are
/// copied (keypoints into cv::KeyPoint, descriptors into an owned cv::Mat).
class PluginDescriptorExtractor final : public DescriptorExtractor {
 public:
  static Result<std::unique_ptr<PluginDescriptorExtractor>> Create(
      std::shared_ptr<const PluginLibrary> library, const std::string& config_yaml = "");
  ~PluginDescriptorExtractor() override;
  PluginDescriptorExtractor(const PluginDescriptorExtractor&) = delete;
  PluginDescriptorExtractor& operator=(const PluginDescriptorExtractor&) = delete;

  std::string name() const override;
  /// image: CV_8UC1 or CV_8UC3 (R,G,B); mask: empty or CV_8UC1 of the same size.
  Result<FeatureSet> DetectAndDescribe(const cv::Mat& image, const cv::Mat& mask = cv::Mat(),
                                       int max_features = 0) override;
  Status Configure(const std::string& config_yaml);

  const PluginInfo& info() const { return library_->info(); }
  const std::shared_ptr<const PluginLibrary>& library() const { return library_; }

 private:
  PluginDescriptorExtractor(std::shared_ptr<const PluginLibrary> library, void* handle);
  Status PluginError(const char* call, int code) const;
  std::shared_ptr<const PluginLibrary> library_;
  void* handle_ = nullptr;
};

/// Runs a renderer's build_map (no instance needed). Returns the plugin's
/// metrics YAML (possibly ""). UNIMPLEMENTED if the renderer has no build_map;
/// CANCELLED (the plugin's code) when `progress` returned false.
Result<std::string> BuildMap(const PluginLibrary& library, const BuildMapRequest& request);

/// A plugin file the scan could not use, and why.
struct RejectedPlugin {
  std::string path;
  Status status;
};

/// Result of PluginHost::ListPlugins.
struct PluginListing {
  std::vector<PluginInfo> plugins;       ///< loadable plugins, search-path order
  std::vector<RejectedPlugin> rejected;  ///< broken or shadowed plugin files
  std::vector<std::string> searched_dirs;
};

class PluginHost {
 public:
  /// Options are validated by Create; the constructor takes them as given
  /// (invalid options make every later call fail with the validation error).
  explicit PluginHost(PluginHostOptions options = {});
  static Result<PluginHost> Create(PluginHostOptions options);

  const PluginHostOptions& options() const { return options_; }

  /// The directories searched, in order (existing or not).
  std::vector<std::string> SearchPath() const;

  /// Absolute path of libnerfvins_<kind>_<name>.so on the search path.
  /// NOT_FOUND lists the directories searched.
  Result<std::string> Find(PluginKind kind, const std::string& name) const;

  /// Loads and validates a plugin by short name, or by path when
  /// `name_or_path` contains '/'. See the error categories above.
  Result<std::shared_ptr<const PluginLibrary>> Load(PluginKind kind,
                                                    const std::string& name_or_path) const;

  /// Load + create an instance configured from `config_yaml` (may be "").
  Result<std::unique_ptr<PluginRenderer>> CreateRenderer(const std::string& name_or_path,
                                                         const std::string& config_yaml = "") const;
  Result<std::unique_ptr<PluginDescriptorExtractor>> CreateDescriptor(
      const std::string& name_or_path, const std::string& config_yaml = "") const;

  /// Load the renderer + its build_map.
  Result<std::string> BuildMap(const std::string& renderer_name_or_path,
                               const BuildMapRequest& request) const;

  /// Scans the search path for libnerfvins_<kind>_<name>.so files and loads
  /// each to read its info. A name found again later on the path is shadowed
  /// (listed in `rejected`), like $PATH. Files that fail to load are listed
  /// in `rejected` with their error. Never fails as a whole.
  PluginListing ListPlugins() const;

 private:
  Result<std::shared_ptr<const PluginLibrary>> LoadFile(const std::string& path,
                                                        const PluginKind* expected_kind) const;
  PluginHostOptions options_;
  Status options_status_;
};

/// Convenience for one-off use (the simulator): a host with `options`, then
/// CreateRenderer(name_or_path, config_yaml).
Result<std::unique_ptr<PluginRenderer>> CreateRendererPlugin(const std::string& name_or_path,
                                                             const std::string& config_yaml = "",
                                                             const PluginHostOptions& options = {});

}  // namespace nerfvins
