// Bearer-token authentication ("authorization: Bearer <token>" metadata).
// An empty token list disables authentication. Tokens are compared in
// constant time (no early exit on the first differing byte, and every
// configured token is compared); their minimum length is a config rule
// (auth.min_token_length). Failed checks are rate-limited per peer address
// (FailureLimiter, auth.max_failures_per_minute).
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <mutex>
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

/// Failed authentication attempts per peer address: a token bucket of
/// `per_minute` failures that refills continuously. While a peer's bucket is
/// empty, every call from it is refused (without looking at its token), so a
/// client cannot try more than about `per_minute` tokens a minute. At most
/// `max_peers` addresses are tracked (the fullest buckets are forgotten
/// first). Thread-safe.
class FailureLimiter {
 public:
  using Clock = std::chrono::steady_clock;
  explicit FailureLimiter(int per_minute, size_t max_peers = 10000);

  /// OK, or RESOURCE_EXHAUSTED ("too many failed authentication attempts")
  /// while `peer` has no failures left.
  Status Check(const std::string& peer, Clock::time_point now = Clock::now());
  /// A failed attempt from `peer`.
  void RecordFailure(const std::string& peer, Clock::time_point now = Clock::now());
  /// Calls refused by Check so far.
  int64_t refused() const;

 private:
  struct Bucket {
    double tokens;
    Clock::time_point last;
  };
  void Refill(Bucket* b, Clock::time_point now) const;

  const double capacity_;
  const double per_second_;
  const size_t max_peers_;
  mutable std::mutex mu_;
  std::map<std::string, Bucket> buckets_;
  int64_t refused_ = 0;
};

/// The address part of a gRPC peer string ("ipv4:127.0.0.1:5000" ->
/// "127.0.0.1", "ipv6:[::1]:5000" -> "::1"); the input when it has no port.
std::string PeerAddress(const std::string& grpc_peer);

/// Equal strings in time independent of where they differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b);

}  // namespace nerfvins::service
