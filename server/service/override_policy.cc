#include "server/service/override_policy.h"

#include <yaml-cpp/yaml.h>

#include "nerfvins/sdk/yaml_reader.h"
#include "server/service/text.h"

namespace nerfvins::service {

namespace {

std::string AllowedText(const std::vector<std::string>& allowed) {
  if (allowed.empty()) return "none: this server accepts no estimator overrides";
  std::string s;
  for (const std::string& k : allowed) s += (s.empty() ? "" : ", ") + k;
  return s;
}

// Walks the document: every leaf's key path must be allowed. `budget`
// counts the nodes visited (aliases are revisited, so it also bounds them).
Status CheckNode(const YAML::Node& node, const std::string& path, int depth,
                 const ClientOverrideOptions& policy, const std::string& origin, int* budget) {
  if (--*budget < 0)
    return InvalidArgumentError(origin + ": more than " + std::to_string(kMaxOverrideNodes) +
                                " YAML nodes (aliases count each time they are used)");
  if (depth > kMaxOverrideDepth)
    return InvalidArgumentError(origin + ": nested deeper than " +
                                std::to_string(kMaxOverrideDepth) + " levels at " +
                                SanitizeText(path));
  if (node.IsMap() && depth < 2) {
    // Sections (depth 0: the document; depth 1: e.g. msckf). Deeper mappings
    // are whole values of one key path (e.g. msckf.triangulation.*) below.
    for (const auto& kv : node) {
      if (!kv.first.IsScalar())
        return InvalidArgumentError(origin + ": keys must be plain names" +
                                    (path.empty() ? "" : " (under " + path + ")"));
      const std::string key = kv.first.Scalar();
      const std::string sub = path.empty() ? key : path + "." + key;
      NV_RETURN_IF_ERROR(CheckNode(kv.second, sub, depth + 1, policy, origin, budget));
    }
    return Status::Ok();
  }
  if (node.IsMap()) {
    for (const auto& kv : node) {
      if (!kv.first.IsScalar())
        return InvalidArgumentError(origin + ": keys must be plain names (under " +
                                    SanitizeText(path) + ")");
      const std::string sub = path + "." + kv.first.Scalar();
      NV_RETURN_IF_ERROR(CheckNode(kv.second, sub, depth + 1, policy, origin, budget));
    }
    return Status::Ok();
  }
  if (node.IsSequence()) {
    for (const auto& v : node) {
      if (--*budget < 0)
        return InvalidArgumentError(origin + ": more than " + std::to_string(kMaxOverrideNodes) +
                                    " YAML nodes");
      if (!v.IsScalar())
        return InvalidArgumentError(origin + ": " + SanitizeText(path) +
                                    " must be a value or a list of values");
    }
  }
  if (!OverrideKeyAllowed(policy.allowed_keys, path)) {
    const std::string value = node.IsScalar() ? " = " + SanitizeText(node.Scalar(), 32) : "";
    return InvalidArgumentError(origin + ": " + SanitizeText(path) + value +
                                ": clients may not set this key on this server "
                                "(client_overrides.allowed_keys: " +
                                AllowedText(policy.allowed_keys) + ")");
  }
  return Status::Ok();
}

void MergeInto(YAML::Node base, const YAML::Node& over) {
  for (const auto& kv : over) {
    const std::string key = kv.first.Scalar();
    YAML::Node b = base[key];
    if (kv.second.IsMap() && b.IsDefined() && b.IsMap()) {
      MergeInto(b, kv.second);
    } else {
      base[key] = kv.second;
    }
  }
}

}  // namespace

bool OverrideKeyAllowed(const std::vector<std::string>& allowed, const std::string& key_path) {
  for (const std::string& a : allowed) {
    if (a == "*" || a == key_path) return true;
    if (a.size() >= 2 && a.compare(a.size() - 2, 2, ".*") == 0) {
      const std::string prefix = a.substr(0, a.size() - 1);  // "tracker."
      if (key_path.compare(0, prefix.size(), prefix) == 0) return true;
    }
  }
  return false;
}

Result<estimator::EstimatorOptions> ApplyClientOverrides(const estimator::EstimatorOptions& base,
                                                         const std::string& overrides_yaml,
                                                         const ClientOverrideOptions& policy,
                                                         const std::string& origin) {
  if (overrides_yaml.size() > kMaxOverrideBytes)
    return InvalidArgumentError(origin + ": " + std::to_string(overrides_yaml.size()) +
                                " bytes; at most " + std::to_string(kMaxOverrideBytes) +
                                " are accepted");
  YAML::Node over;
  try {
    over = YAML::Load(overrides_yaml);
  } catch (const YAML::Exception& e) {
    return InvalidArgumentError(origin + ": YAML parse error at line " +
                                std::to_string(e.mark.line + 1) + ": " + SanitizeText(e.msg));
  } catch (const std::exception& e) {
    return InvalidArgumentError(origin + ": YAML parse error: " + SanitizeText(e.what()));
  }
  if (!over.IsDefined() || over.IsNull()) return base;
  if (!over.IsMap())
    return InvalidArgumentError(origin + ": expected a YAML mapping of estimator options");
  int budget = kMaxOverrideNodes;
  try {
    NV_RETURN_IF_ERROR(CheckNode(over, "", 0, policy, origin, &budget));
    NV_ASSIGN_OR_RETURN(
        YAML::Node merged,
        YamlReader::ParseString(estimator::EstimatorOptionsToYaml(base), "<preset>"));
    MergeInto(merged, over);
    YAML::Emitter e;
    e << merged;
    Result<estimator::EstimatorOptions> o =
        estimator::LoadEstimatorOptionsFromString(std::string(e.c_str()) + "\n", origin);
    if (!o.ok()) return InvalidArgumentError(SanitizeText(o.status().message(), 400));
    return o;
  } catch (const std::exception& e) {
    return InvalidArgumentError(origin + ": " + SanitizeText(e.what()));
  }
}

}  // namespace nerfvins::service
