// Bearer-token authentication ("authorization: Bearer <token>" metadata).
// An empty token list disables authentication. Tokens are compared in
// constant time (no early exit on the first differing byte).
#pragma once

#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::service {

class TokenAuthenticator {
 public:
  explicit TokenAuthenticator(std::vector<std::string> tokens) : tokens_(std::move(tokens)) {}

  bool enabled() const { return !tokens_.empty(); }

  /// `authorization`: the metadata value, nullptr when absent. OK, or
  /// UNAUTHENTICATED saying what was wrong (missing, not "Bearer <token>",
  /// an unknown token). The token itself is never echoed.
  Status Check(const std::string* authorization) const;

 private:
  std::vector<std::string> tokens_;
};

/// Equal strings in time independent of where they differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b);

}  // namespace nerfvins::service
