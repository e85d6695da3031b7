#include "server/plugin_host/plugin_host.h"

#include <dlfcn.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace nerfvins {

namespace {

constexpr const char* kFilePrefix = "libnerfvins_";
constexpr const char* kFileSuffix = ".so";

std::string AbiString(uint32_t major, uint32_t minor) {
  return std::to_string(major) + "." + std::to_string(minor);
}

bool IsValidPluginName(const std::string& name) {
  if (name.empty()) return false;
  for (char c : name)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) return false;
  return true;
}

std::string JoinDirs(const std::vector<std::string>& dirs) {
  if (dirs.empty()) return "(no directories)";
  std::string s;
  for (size_t i = 0; i < dirs.size(); ++i) {
    if (i) s += ", ";
    s += dirs[i];
  }
  return s;
}

std::string DlError() {
  const char* e = dlerror();
  return e ? std::string(e) : std::string("(no dlerror message)");
}

/// The directory of the running executable (from /proc/self/exe), or "".
std::string ExecutableDir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  return exe.parent_path().string();
}

std::string Normalize(const std::string& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(fs::path(dir), ec);
  if (ec) p = fs::path(dir);
  std::string s = p.lexically_normal().string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------
// Kinds, names, options
// ---------------------------------------------------------------------------

const char* PluginKindName(PluginKind kind) {
  switch (kind) {
    case PluginKind::kRenderer:
      return "renderer";
    case PluginKind::kDescriptor:
      return "descriptor";
  }
  return "unknown";
}

Result<PluginKind> ParsePluginKind(const std::string& name) {
  if (name == "renderer") return PluginKind::kRenderer;
  if (name == "descriptor") return PluginKind::kDescriptor;
  return InvalidArgumentError("unknown plugin kind '" + name +
                              "' (expected renderer or descriptor)");
}

std::string PluginFileName(PluginKind kind, const std::string& name) {
  return std::string(kFilePrefix) + PluginKindName(kind) + "_" + name + kFileSuffix;
}

Status PluginHostOptions::Validate() const {
  for (size_t i = 0; i < search_dirs.size(); ++i) {
    if (search_dirs[i].empty())
      return InvalidArgumentError("plugins.search_dirs[" + std::to_string(i) + "] is empty");
  }
  if (required_abi_minor < 0 || required_abi_minor > NV_ABI_MINOR)
    return InvalidArgumentError("plugins.required_abi_minor must be in [0, " +
                                std::to_string(NV_ABI_MINOR) + "] (this host implements ABI " +
                                AbiString(NV_ABI_MAJOR, NV_ABI_MINOR) + "), got " +
                                std::to_string(required_abi_minor));
  return Status::Ok();
}

Result<PluginHostOptions> PluginHostOptionsFromYaml(const YAML::Node& node,
                                                    const std::string& key_path) {
  PluginHostOptions o;
  if (!node || node.IsNull()) return o;
  if (!node.IsMap()) return InvalidArgumentError(key_path + " must be a mapping");
  try {
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      const std::string path = key_path + "." + key;
      const YAML::Node& v = kv.second;
      if (key == "search_dirs") {
        if (!v.IsSequence()) return InvalidArgumentError(path + " must be a list of directories");
        o.search_dirs.clear();
        for (size_t i = 0; i < v.size(); ++i) {
          if (!v[i].IsScalar())
            return InvalidArgumentError(path + "[" + std::to_string(i) + "] must be a string");
          o.search_dirs.push_back(v[i].as<std::string>());
        }
      } else if (key == "use_env_path" || key == "use_default_dir") {
        bool b = false;
        if (!v.IsScalar() || !YAML::convert<bool>::decode(v, b))
          return InvalidArgumentError(path + " must be true or false, got '" +
                                      (v.IsScalar() ? v.Scalar() : std::string("(not a scalar)")) +
                                      "'");
        (key == "use_env_path" ? o.use_env_path : o.use_default_dir) = b;
      } else if (key == "required_abi_minor") {
        int x = 0;
        if (!v.IsScalar() || !YAML::convert<int>::decode(v, x))
          return InvalidArgumentError(path + " must be an integer");
        o.required_abi_minor = x;
      } else {
        return InvalidArgumentError(path +
                                    ": unknown key (expected search_dirs, use_env_path, "
                                    "use_default_dir, required_abi_minor)");
      }
    }
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(key_path + ": " + e.what());
  }
  Status s = o.Validate();
  if (!s.ok()) {
    // Validate() names fields under "plugins."; restate under key_path.
    std::string m = s.message();
    if (key_path != "plugins" && m.rfind("plugins.", 0) == 0) m = key_path + m.substr(7);
    return Status(s.code(), m);
  }
  return o;
}

Result<PluginHostOptions> ParsePluginHostOptions(const std::string& yaml_text,
                                                 const std::string& key_path) {
  YAML::Node node;
  try {
    node = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(key_path + ": invalid YAML: " + e.what());
  }
  return PluginHostOptionsFromYaml(node, key_path);
}

// ---------------------------------------------------------------------------
// PluginLibrary
// ---------------------------------------------------------------------------

PluginLibrary::~PluginLibrary() {
  if (dl_handle_ != nullptr) dlclose(dl_handle_);
}

std::string PluginLibrary::Label() const {
  return std::string(PluginKindName(info_.kind)) + " plugin '" + info_.name + "' (" + info_.path +
         ")";
}

// ---------------------------------------------------------------------------
// PluginHost
// ---------------------------------------------------------------------------

PluginHost::PluginHost(PluginHostOptions options)
    : options_(std::move(options)), options_status_(options_.Validate()) {}

Result<PluginHost> PluginHost::Create(PluginHostOptions options) {
  Status s = options.Validate();
  if (!s.ok()) return s;
  return PluginHost(std::move(options));
}

std::vector<std::string> PluginHost::SearchPath() const {
  std::vector<std::string> dirs;
  std::set<std::string> seen;
  auto add = [&](const std::string& d) {
    if (d.empty()) return;
    const std::string n = Normalize(d);
    if (seen.insert(n).second) dirs.push_back(n);
  };
  for (const auto& d : options_.search_dirs) add(d);
  if (options_.use_env_path) {
    if (const char* env = std::getenv("NERFVINS_PLUGIN_PATH"); env && *env) {
      std::stringstream ss(env);
      std::string item;
      while (std::getline(ss, item, ':')) add(item);
    }
  }
  if (options_.use_default_dir) {
    const std::string exe_dir = ExecutableDir();
    if (!exe_dir.empty()) add((fs::path(exe_dir) / ".." / "lib" / "nerfvins" / "plugins").string());
  }
  return dirs;
}

Result<std::string> PluginHost::Find(PluginKind kind, const std::string& name) const {
  if (!options_status_.ok()) return options_status_;
  if (!IsValidPluginName(name))
    return InvalidArgumentError(std::string("invalid ") + PluginKindName(kind) + " plugin name '" +
                                name + "' (use lower-case letters, digits and '_', or a path)");
  const std::string file = PluginFileName(kind, name);
  const std::vector<std::string> dirs = SearchPath();
  for (const auto& d : dirs) {
    std::error_code ec;
    const fs::path p = fs::path(d) / file;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return NotFoundError(std::string(PluginKindName(kind)) + " plugin '" + name + "' not found: no " +
                       file + " in the search path [" + JoinDirs(dirs) +
                       "] (set plugins.search_dirs or NERFVINS_PLUGIN_PATH)");
}

Result<std::shared_ptr<const PluginLibrary>> PluginHost::Load(
    PluginKind kind, const std::string& name_or_path) const {
  if (!options_status_.ok()) return options_status_;
  if (name_or_path.find('/') != std::string::npos) {
    std::error_code ec;
    if (!fs::is_regular_file(name_or_path, ec))
      return NotFoundError(std::string(PluginKindName(kind)) + " plugin file '" + name_or_path +
                           "' does not exist or is not a regular file");
    return LoadFile(Normalize(name_or_path), &kind);
  }
  NV_ASSIGN_OR_RETURN(const std::string path, Find(kind, name_or_path));
  return LoadFile(path, &kind);
}

Result<std::shared_ptr<const PluginLibrary>> PluginHost::LoadFile(
    const std::string& path, const PluginKind* expected_kind) const {
  const std::string what = std::string(expected_kind ? PluginKindName(*expected_kind) : "plugin") +
                           (expected_kind ? " plugin" : "") + " library '" + path + "'";
  dlerror();  // clear
  void* dl = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (dl == nullptr) return InternalError("cannot load " + what + ": dlopen failed: " + DlError());

  // From here on the library is owned by `lib` (dlclose on every error path).
  std::shared_ptr<PluginLibrary> lib(new PluginLibrary());
  lib->dl_handle_ = dl;

  dlerror();
  void* sym = dlsym(dl, NV_PLUGIN_ENTRY_V1);
  if (sym == nullptr) {
    const std::string dl_msg = DlError();
    for (int major = 2; major <= 9; ++major) {
      const std::string other = "nerfvins_plugin_v" + std::to_string(major);
      if (dlsym(dl, other.c_str()) != nullptr)
        return FailedPreconditionError(what + " is incompatible: it exports " + other +
                                       " (plugin ABI " + std::to_string(major) + ".x), host ABI " +
                                       AbiString(NV_ABI_MAJOR, NV_ABI_MINOR));
    }
    return UnimplementedError(what + " is not a NeRF-VINS plugin: it has no entry point '" +
                              NV_PLUGIN_ENTRY_V1 + "' (" + dl_msg + ")");
  }
  nv_plugin_entry_v1_fn entry;
  static_assert(sizeof(entry) == sizeof(sym), "function and object pointers differ in size");
  std::memcpy(&entry, &sym, sizeof(entry));

  nv_plugin_v1 s;
  std::memset(&s, 0, sizeof(s));
  s.struct_size = sizeof(nv_plugin_v1);
  const int rc = entry(&s);
  if (rc != 0)
    return InternalError(what + ": entry point " + NV_PLUGIN_ENTRY_V1 + " returned " +
                         std::to_string(rc));

  if (s.abi_major != NV_ABI_MAJOR ||
      s.abi_minor < static_cast<uint32_t>(options_.required_abi_minor))
    return FailedPreconditionError(
        what + " is incompatible: plugin ABI " + AbiString(s.abi_major, s.abi_minor) +
        ", host ABI " + AbiString(NV_ABI_MAJOR, NV_ABI_MINOR) + " (the host needs ABI major " +
        std::to_string(NV_ABI_MAJOR) + ", minor >= " + std::to_string(options_.required_abi_minor) +
        ")");

  if (s.kind != NV_KIND_RENDERER && s.kind != NV_KIND_DESCRIPTOR)
    return InvalidArgumentError(what + " reports an unknown kind " + std::to_string(s.kind) +
                                " (expected 1 = renderer or 2 = descriptor)");
  const PluginKind kind = static_cast<PluginKind>(s.kind);
  if (s.name == nullptr || !IsValidPluginName(s.name))
    return InvalidArgumentError(what + " reports an invalid name '" +
                                std::string(s.name ? s.name : "(NULL)") +
                                "' (lower-case letters, digits and '_')");
  const std::string name = s.name;
  if (expected_kind != nullptr && kind != *expected_kind)
    return InvalidArgumentError(what + " is a " + PluginKindName(kind) + " plugin ('" + name +
                                "'), not a " + PluginKindName(*expected_kind) + " plugin");
  const std::string expected_file = PluginFileName(kind, name);
  const std::string file = fs::path(path).filename().string();
  if (file != expected_file)
    return InvalidArgumentError(what + " reports the " + PluginKindName(kind) + " name '" + name +
                                "', which does not match its file name (expected " + expected_file +
                                ")");

  lib->info_.name = name;
  lib->info_.kind = kind;
  lib->info_.version = s.version ? s.version : "";
  lib->info_.abi_major = s.abi_major;
  lib->info_.abi_minor = s.abi_minor;
  lib->info_.path = path;
  lib->info_.description = s.description ? s.description : "";
  if (s.version == nullptr) return InvalidArgumentError(lib->Label() + " reports a NULL version");

  auto missing = [&](const char* fn) {
    return UnimplementedError(lib->Label() + ": required vtable function '" + fn + "' is NULL");
  };
  if (kind == PluginKind::kRenderer) {
    const nv_renderer_vtable_v1* vt = s.renderer;
    if (vt == nullptr) return UnimplementedError(lib->Label() + ": the renderer vtable is NULL");
    if (s.descriptor != nullptr)
      return InvalidArgumentError(lib->Label() +
                                  ": a renderer must leave the descriptor vtable NULL");
    if (!vt->create) return missing("create");
    if (!vt->destroy) return missing("destroy");
    if (!vt->configure) return missing("configure");
    if (!vt->load_map) return missing("load_map");
    if (!vt->render) return missing("render");
    if (!vt->last_error) return missing("last_error");
    lib->renderer_ = vt;
    lib->info_.has_build_map = vt->build_map != nullptr;
  } else {
    const nv_descriptor_vtable_v1* vt = s.descriptor;
    if (vt == nullptr) return UnimplementedError(lib->Label() + ": the descriptor vtable is NULL");
    if (s.renderer != nullptr)
      return InvalidArgumentError(lib->Label() +
                                  ": a descriptor must leave the renderer vtable NULL");
    if (!vt->create) return missing("create");
    if (!vt->destroy) return missing("destroy");
    if (!vt->configure) return missing("configure");
    if (!vt->detect_describe) return missing("detect_describe");
    if (!vt->last_error) return missing("last_error");
    lib->descriptor_ = vt;
  }
  return std::shared_ptr<const PluginLibrary>(std::move(lib));
}

Result<std::unique_ptr<PluginRenderer>> PluginHost::CreateRenderer(
    const std::string& name_or_path, const std::string& config_yaml) const {
  NV_ASSIGN_OR_RETURN(auto lib, Load(PluginKind::kRenderer, name_or_path));
  return PluginRenderer::Create(std::move(lib), config_yaml);
}

Result<std::unique_ptr<PluginDescriptorExtractor>> PluginHost::CreateDescriptor(
    const std::string& name_or_path, const std::string& config_yaml) const {
  NV_ASSIGN_OR_RETURN(auto lib, Load(PluginKind::kDescriptor, name_or_path));
  return PluginDescriptorExtractor::Create(std::move(lib), config_yaml);
}

Result<std::string> PluginHost::BuildMap(const std::string& renderer_name_or_path,
                                         const BuildMapRequest& request) const {
  NV_ASSIGN_OR_RETURN(auto lib, Load(PluginKind::kRenderer, renderer_name_or_path));
  return nerfvins::BuildMap(*lib, request);
}

PluginListing PluginHost::ListPlugins() const {
  PluginListing listing;
  if (!options_status_.ok()) {
    listing.rejected.push_back({"(options)", options_status_});
    return listing;
  }
  listing.searched_dirs = SearchPath();
  std::map<std::pair<int, std::string>, std::string> first_path;
  for (const auto& dir : listing.searched_dirs) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) continue;
    std::vector<std::string> files;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string f = it->path().filename().string();
      if (f.rfind(kFilePrefix, 0) == 0 && f.size() > std::strlen(kFileSuffix) &&
          f.compare(f.size() - 3, 3, kFileSuffix) == 0)
        files.push_back(f);
    }
    if (ec) {
      listing.rejected.push_back(
          {dir, UnavailableError("cannot list plugin directory '" + dir + "': " + ec.message())});
      continue;
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      const std::string path = (fs::path(dir) / f).string();
      // libnerfvins_<kind>_<name>.so
      const std::string stem = f.substr(
          std::strlen(kFilePrefix), f.size() - std::strlen(kFilePrefix) - std::strlen(kFileSuffix));
      PluginKind kind;
      std::string name;
      if (stem.rfind("renderer_", 0) == 0) {
        kind = PluginKind::kRenderer;
        name = stem.substr(9);
      } else if (stem.rfind("descriptor_", 0) == 0) {
        kind = PluginKind::kDescriptor;
        name = stem.substr(11);
      } else {
        continue;  // some other nerfvins library, not a plugin
      }
      const auto key = std::make_pair(static_cast<int>(kind), name);
      if (auto it = first_path.find(key); it != first_path.end()) {
        listing.rejected.push_back({path, Status(StatusCode::kAlreadyExists,
                                                 std::string(PluginKindName(kind)) + " plugin '" +
                                                     name + "' is shadowed by " + it->second)});
        continue;
      }
      first_path[key] = path;
      Result<std::shared_ptr<const PluginLibrary>> lib = LoadFile(path, &kind);
      if (lib.ok()) {
        listing.plugins.push_back((*lib)->info());
      } else {
        listing.rejected.push_back({path, lib.status()});
      }
    }
  }
  return listing;
}

Result<std::unique_ptr<PluginRenderer>> CreateRendererPlugin(const std::string& name_or_path,
                                                             const std::string& config_yaml,
                                                             const PluginHostOptions& options) {
  NV_ASSIGN_OR_RETURN(PluginHost host, PluginHost::Create(options));
  return host.CreateRenderer(name_or_path, config_yaml);
}

}  // namespace nerfvins
