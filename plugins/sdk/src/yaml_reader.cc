#include "nerfvins/sdk/yaml_reader.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace nerfvins {

namespace {

std::string NodeText(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a mapping";
  return "null";
}

// Small edit distance for "did you mean" hints.
size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

}  // namespace

YamlReader::YamlReader(const YAML::Node& node, std::string path)
    : node_(node), path_(std::move(path)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
    valid_ = false;
    invalid_message_ = (path_.empty() ? std::string("<root>") : path_) +
                       ": expected a mapping, found " + NodeText(node_);
  }
}

Result<YAML::Node> YamlReader::ParseString(const std::string& text, const std::string& origin) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(origin + ":" + std::to_string(e.mark.line + 1) +
                                ": YAML parse error: " + e.msg);
  }
}

Result<YAML::Node> YamlReader::ParseFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseString(ss.str(), path);
}

bool YamlReader::Has(const std::string& key) const {
  return valid_ && node_.IsMap() && node_[key].IsDefined();
}

std::string YamlReader::KeyPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

Status YamlReader::TypeError(const std::string& key, const char* expected) const {
  return InvalidArgumentError(KeyPath(key) + ": expected " + expected + ", found " +
                              NodeText(node_[key]));
}

#define NV_YAML_PRECHECK(key)                                         \
  asked_.insert(key);                                                 \
  if (!valid_) return InvalidArgumentError(invalid_message_);         \
  if (!node_.IsMap() || !node_[key].IsDefined()) return Status::Ok(); \
  used_.insert(key);                                                  \
  const YAML::Node n = node_[key]

Status YamlReader::Get(const std::string& key, bool* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsScalar()) return TypeError(key, "a boolean");
  try {
    *out = n.as<bool>();
  } catch (const YAML::Exception&) {
    return TypeError(key, "a boolean (true/false)");
  }
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, int* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsScalar()) return TypeError(key, "an integer");
  try {
    *out = n.as<int>();
  } catch (const YAML::Exception&) {
    return TypeError(key, "an integer");
  }
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, int64_t* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsScalar()) return TypeError(key, "an integer");
  try {
    *out = n.as<int64_t>();
  } catch (const YAML::Exception&) {
    return TypeError(key, "an integer");
  }
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, double* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsScalar()) return TypeError(key, "a number");
  double v;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    return TypeError(key, "a number");
  }
  if (!std::isfinite(v))
    return InvalidArgumentError(KeyPath(key) + ": must be finite, found " + NodeText(n));
  *out = v;
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, std::string* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsScalar()) return TypeError(key, "a string");
  *out = n.Scalar();
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, std::vector<double>* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsSequence()) return TypeError(key, "a list of numbers");
  std::vector<double> v;
  for (size_t i = 0; i < n.size(); ++i) {
    try {
      v.push_back(n[i].as<double>());
    } catch (const YAML::Exception&) {
      return InvalidArgumentError(KeyPath(key) + "[" + std::to_string(i) +
                                  "]: expected a number, found " + NodeText(n[i]));
    }
    if (!std::isfinite(v.back()))
      return InvalidArgumentError(KeyPath(key) + "[" + std::to_string(i) + "]: must be finite");
  }
  *out = std::move(v);
  return Status::Ok();
}

Status YamlReader::Get(const std::string& key, std::vector<std::string>* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsSequence()) return TypeError(key, "a list of strings");
  std::vector<std::string> v;
  for (size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar())
      return InvalidArgumentError(KeyPath(key) + "[" + std::to_string(i) +
                                  "]: expected a string, found " + NodeText(n[i]));
    v.push_back(n[i].Scalar());
  }
  *out = std::move(v);
  return Status::Ok();
}

Status YamlReader::GetMatrix(const std::string& key, int rows, int cols, Eigen::MatrixXd* out) {
  NV_YAML_PRECHECK(key);
  if (!n.IsSequence()) return TypeError(key, "a list");
  std::vector<double> flat;
  const bool nested = n.size() > 0 && n[0].IsSequence();
  try {
    if (nested) {
      if (static_cast<int>(n.size()) != rows)
        return InvalidArgumentError(KeyPath(key) + ": expected " + std::to_string(rows) +
                                    " rows, found " + std::to_string(n.size()));
      for (size_t r = 0; r < n.size(); ++r) {
        if (!n[r].IsSequence() || static_cast<int>(n[r].size()) != cols)
          return InvalidArgumentError(KeyPath(key) + "[" + std::to_string(r) +
                                      "]: expected a row of " + std::to_string(cols) + " numbers");
        for (size_t c = 0; c < n[r].size(); ++c) flat.push_back(n[r][c].as<double>());
      }
    } else {
      if (static_cast<int>(n.size()) != rows * cols)
        return InvalidArgumentError(KeyPath(key) + ": expected " + std::to_string(rows * cols) +
                                    " numbers, found " + std::to_string(n.size()));
      for (size_t i = 0; i < n.size(); ++i) flat.push_back(n[i].as<double>());
    }
  } catch (const YAML::Exception&) {
    return TypeError(key, "numbers");
  }
  Eigen::MatrixXd M(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      M(r, c) = flat[r * cols + c];
      if (!std::isfinite(M(r, c))) return InvalidArgumentError(KeyPath(key) + ": must be finite");
    }
  *out = M;
  return Status::Ok();
}

Status YamlReader::Child(const std::string& key, YamlReader* child) {
  asked_.insert(key);
  if (!valid_) return InvalidArgumentError(invalid_message_);
  if (!node_.IsMap() || !node_[key].IsDefined()) {
    *child = YamlReader(YAML::Node(), KeyPath(key));
    return Status::Ok();
  }
  used_.insert(key);
  const YAML::Node n = node_[key];
  if (!n.IsNull() && !n.IsMap()) return TypeError(key, "a mapping");
  *child = YamlReader(n, KeyPath(key));
  return Status::Ok();
}

YAML::Node YamlReader::Raw(const std::string& key) {
  asked_.insert(key);
  if (!valid_ || !node_.IsMap() || !node_[key].IsDefined())
    return YAML::Node(YAML::NodeType::Undefined);
  used_.insert(key);
  return node_[key];
}

Status YamlReader::Finish() const {
  if (!valid_) return InvalidArgumentError(invalid_message_);
  if (!node_.IsMap()) return Status::Ok();
  const std::set<std::string>& known = asked_;
  for (const auto& kv : node_) {
    const std::string key = kv.first.Scalar();
    if (used_.count(key)) continue;
    // The caller read every key it knows; suggest the nearest of them.
    std::string hint;
    size_t best = 3;
    for (const auto& k : known) {
      const size_t d = EditDistance(key, k);
      if (d < best) best = d, hint = k;
    }
    std::string msg = KeyPath(key) + ": unknown key";
    if (!hint.empty()) msg += " (did you mean '" + hint + "'?)";
    return InvalidArgumentError(msg);
  }
  return Status::Ok();
}

}  // namespace nerfvins
