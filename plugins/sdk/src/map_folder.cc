// The map folder's keyframe images and model checksum (nerfvins/sdk/map_folder.h).
#include "nerfvins/sdk/map_folder.h"

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "nerfvins/sdk/sha256.h"

namespace nerfvins::map {

namespace fs = std::filesystem;

std::string KeyframeImageName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "images/%06d.png", index);
  return name;
}

std::string ResolveMapPath(const std::string& map_dir, const std::string& file_path) {
  const fs::path p(file_path);
  return (p.is_absolute() ? p : fs::path(map_dir) / p).lexically_normal().string();
}

Status CheckKeyframeImages(const std::string& map_dir, const TransformsJson& t) {
  const std::string file = (fs::path(map_dir) / kTransformsFile).string();
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const std::string image = ResolveMapPath(map_dir, t.frames[i].file_path);
    std::error_code ec;
    if (!fs::is_regular_file(image, ec))
      return NotFoundError(file + ": frames[" + std::to_string(i) + "].file_path: image '" + image +
                           "' not found");
  }
  return Status::Ok();
}

ModelChecksumCache& ModelChecksumCache::Global() {
  static ModelChecksumCache cache;
  return cache;
}

int ModelChecksumCache::files_hashed() const {
  std::lock_guard<std::mutex> lock(mu_);
  return files_hashed_;
}

Status ModelChecksumCache::Verify(const std::string& path, const std::string& expected,
                                  const std::string& map_yaml, std::string* actual) {
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(fs::path(path), ec);
  const std::string key =
      ec ? fs::absolute(path, ec).lexically_normal().string() : canonical.string();
  if (!fs::is_regular_file(key, ec))
    return NotFoundError("model file '" + path + "' (map.yaml " + map_yaml +
                         ": model_file) not found");
  const uintmax_t size = fs::file_size(key, ec);
  if (ec)
    return DataLossError("cannot read the size of model file '" + path + "': " + ec.message());
  const fs::file_time_type mtime = fs::last_write_time(key, ec);
  if (ec)
    return DataLossError("cannot read the modification time of model file '" + path +
                         "': " + ec.message());
  const int64_t mtime_ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(mtime.time_since_epoch()).count();

  std::string digest;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const auto it = entries_.find(key);
    if (it != entries_.end() && it->second.size == size && it->second.mtime_ns == mtime_ns)
      digest = it->second.sha256;
  }
  if (digest.empty()) {
    // Hash outside the lock: other maps verify meanwhile.
    NV_ASSIGN_OR_RETURN(digest, Sha256File(key));
    std::lock_guard<std::mutex> lock(mu_);
    ++files_hashed_;
    entries_[key] = Entry{size, mtime_ns, digest};
  }
  if (actual != nullptr) *actual = digest;
  if (digest != expected)
    return DataLossError("model file '" + path + "' does not match its checksum: map.yaml (" +
                         map_yaml + ") gives model_sha256 " + expected +
                         ", the file's SHA-256 is " + digest +
                         " (the file was modified or is corrupt; rebuild the map with "
                         "nerfvins-map build)");
  return Status::Ok();
}

Status VerifyModelChecksum(const std::string& map_dir, const MapYaml& map,
                           ModelChecksumCache* cache) {
  if (map.model_file.empty() || map.model_sha256.empty()) return Status::Ok();
  if (cache == nullptr) cache = &ModelChecksumCache::Global();
  return cache->Verify(ResolveMapPath(map_dir, map.model_file), map.model_sha256,
                       (fs::path(map_dir) / kMapYamlFile).string());
}

Result<MapYaml> OpenMapFolder(const std::string& map_dir, ModelChecksumCache* cache) {
  std::error_code ec;
  if (!fs::is_directory(map_dir, ec))
    return NotFoundError("map folder '" + map_dir + "' not found");
  const std::string yaml_path = (fs::path(map_dir) / kMapYamlFile).string();
  if (!fs::is_regular_file(yaml_path, ec))
    return NotFoundError("map folder '" + map_dir +
                         "' has no map.yaml (build one with nerfvins-map build; see "
                         "docs/MAP_FORMAT.md)");
  NV_ASSIGN_OR_RETURN(MapYaml yaml, ReadMapYaml(yaml_path));
  NV_RETURN_IF_ERROR(VerifyModelChecksum(map_dir, yaml, cache));
  return yaml;
}

}  // namespace nerfvins::map
