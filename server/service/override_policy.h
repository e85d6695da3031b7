// The server's policy on estimator overrides sent by clients
// (SessionOpen.estimator_overrides_yaml; issue 17, finding 1).
//
// A client may set only the keys the server config allows
// (client_overrides.allowed_keys: dotted key paths, "section.*" or "*"; the
// default is ClientOverrideOptions::DefaultAllowedOverrideKeys, a short list
// of keys whose every valid value is cheap). Every value then has to pass the
// options' own Validate(), whose ranges bound the work and memory a value can
// ask for (server/estimator/options.h and the modules' option structs).
//
// Checked, in order, all before the estimator exists (every failure is
// INVALID_ARGUMENT and names `origin`, the key path and the rule):
//   * the document: at most kMaxOverrideBytes, YAML, a mapping, at most
//     kMaxOverrideNodes nodes (aliases count every time they are reached, so a
//     "billion laughs" document is refused after the budget) and nesting of
//     at most kMaxOverrideDepth;
//   * every leaf key path is allowed by the policy;
//   * merged over the session's preset (mappings merge key by key), the
//     options load (unknown keys and wrong types are errors naming the path)
//     and validate (ranges).
// The echo of client values in messages is capped and escaped (text.h).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"
#include "server/estimator/options.h"
#include "server/service/server_options.h"

namespace nerfvins::service {

constexpr size_t kMaxOverrideBytes = 16 * 1024;
constexpr int kMaxOverrideNodes = 2000;
constexpr int kMaxOverrideDepth = 8;

/// Whether `key_path` ("tracker.num_features") is allowed by `allowed`
/// (exact paths, "section.*" prefixes, "*").
bool OverrideKeyAllowed(const std::vector<std::string>& allowed, const std::string& key_path);

/// `overrides_yaml` checked against `policy` and merged over `base`, then
/// loaded and validated (see the file comment).
Result<estimator::EstimatorOptions> ApplyClientOverrides(const estimator::EstimatorOptions& base,
                                                         const std::string& overrides_yaml,
                                                         const ClientOverrideOptions& policy,
                                                         const std::string& origin);

}  // namespace nerfvins::service
