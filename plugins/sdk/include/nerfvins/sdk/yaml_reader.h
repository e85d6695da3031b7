// YamlReader: maps a YAML mapping 1:1 onto an options struct, with errors
// that name the key path, and rejection of unknown keys.
//
//   YamlReader r(node, "estimator.tracker");
//   NV_RETURN_IF_ERROR(r.Get("num_features", &opts.num_features));
//   NV_RETURN_IF_ERROR(r.Get("histogram", &opts.histogram));
//   YamlReader sub;
//   NV_RETURN_IF_ERROR(r.Child("ransac", &sub));  // absent -> empty reader
//   ...
//   NV_RETURN_IF_ERROR(r.Finish());  // "estimator.tracker.num_feature: unknown key"
//
// Keys that are absent leave the default in place. A present key of the wrong
// type is an error naming the path, the expected type and the text found.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <set>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins {

class YamlReader {
 public:
  YamlReader() = default;
  /// `node` must be a map, null or undefined (treated as empty).
  YamlReader(const YAML::Node& node, std::string path);

  /// Parses a YAML document; errors name `origin` (a file name or "<string>").
  static Result<YAML::Node> ParseString(const std::string& text, const std::string& origin);
  static Result<YAML::Node> ParseFile(const std::string& path);

  const std::string& path() const { return path_; }
  bool Has(const std::string& key) const;
  /// Full key path for messages: "<path>.<key>".
  std::string KeyPath(const std::string& key) const;

  Status Get(const std::string& key, bool* out);
  Status Get(const std::string& key, int* out);
  Status Get(const std::string& key, int64_t* out);
  Status Get(const std::string& key, double* out);
  Status Get(const std::string& key, std::string* out);
  Status Get(const std::string& key, std::vector<double>* out);
  Status Get(const std::string& key, std::vector<std::string>* out);
  /// A fixed-size vector/matrix given as a flat list (row-major) or a list of rows.
  Status GetMatrix(const std::string& key, int rows, int cols, Eigen::MatrixXd* out);

  /// Reads a sub-mapping into `child` (empty if absent); the key counts as used.
  Status Child(const std::string& key, YamlReader* child);
  /// The raw node of a key (marks it used); undefined if absent.
  YAML::Node Raw(const std::string& key);

  /// Error if any key of the mapping was never read.
  Status Finish() const;

 private:
  Status TypeError(const std::string& key, const char* expected) const;

  YAML::Node node_;
  std::string path_;
  std::set<std::string> used_;   // keys present and read
  std::set<std::string> asked_;  // every key the caller asked for (for hints)
  bool valid_ = true;
  std::string invalid_message_;
};

}  // namespace nerfvins
