#include "server/service/auth.h"

#include <algorithm>
#include <cctype>
#include <iterator>

namespace nerfvins::service {

bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  const size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= x ^ y;
  }
  return diff == 0;
}

Status TokenAuthenticator::Check(const std::string* authorization) const {
  if (!enabled()) return Status::Ok();
  if (authorization == nullptr || authorization->empty())
    return UnauthenticatedError(
        "missing 'authorization: Bearer <token>' metadata (this server requires a token)");
  const std::string& v = *authorization;
  static const std::string kScheme = "bearer ";
  bool scheme_ok = v.size() > kScheme.size();
  for (size_t i = 0; scheme_ok && i < kScheme.size(); ++i) {
    scheme_ok = std::tolower(static_cast<unsigned char>(v[i])) == kScheme[i];
  }
  if (!scheme_ok)
    return UnauthenticatedError("the 'authorization' metadata must be 'Bearer <token>'");
  const std::string token = v.substr(kScheme.size());
  bool match = false;
  for (const std::string& t : tokens_) match |= ConstantTimeEquals(token, t);
  if (!match) return UnauthenticatedError("invalid bearer token");
  return Status::Ok();
}

FailureLimiter::FailureLimiter(int per_minute, size_t max_peers)
    : capacity_(std::max(1, per_minute)),
      per_second_(std::max(1, per_minute) / 60.0),
      max_peers_(std::max<size_t>(1, max_peers)) {}

void FailureLimiter::Refill(Bucket* b, Clock::time_point now) const {
  const double dt = std::chrono::duration<double>(now - b->last).count();
  if (dt > 0) {
    b->tokens = std::min(capacity_, b->tokens + dt * per_second_);
    b->last = now;
  }
}

Status FailureLimiter::Check(const std::string& peer, Clock::time_point now) {
  std::lock_guard<std::mutex> lk(mu_);
  auto it = buckets_.find(peer);
  if (it == buckets_.end()) return Status::Ok();
  Refill(&it->second, now);
  if (it->second.tokens >= 1.0) return Status::Ok();
  ++refused_;
  const double wait_s = (1.0 - it->second.tokens) / per_second_;
  return ResourceExhaustedError(
      "too many failed authentication attempts from this address (auth.max_failures_per_minute = " +
      std::to_string(static_cast<int>(capacity_)) + "); retry in " +
      std::to_string(static_cast<int>(wait_s) + 1) + " s");
}

void FailureLimiter::RecordFailure(const std::string& peer, Clock::time_point now) {
  std::lock_guard<std::mutex> lk(mu_);
  auto it = buckets_.find(peer);
  if (it == buckets_.end()) {
    if (buckets_.size() >= max_peers_) {
      // Forget the peers that have refilled the most (the least suspicious).
      for (auto b = buckets_.begin(); b != buckets_.end();) {
        Refill(&b->second, now);
        b = b->second.tokens >= capacity_ ? buckets_.erase(b) : std::next(b);
      }
      if (buckets_.size() >= max_peers_) buckets_.erase(buckets_.begin());
    }
    it = buckets_.emplace(peer, Bucket{capacity_, now}).first;
  }
  Refill(&it->second, now);
  it->second.tokens = std::max(0.0, it->second.tokens - 1.0);
}

int64_t FailureLimiter::refused() const {
  std::lock_guard<std::mutex> lk(mu_);
  return refused_;
}

std::string PeerAddress(const std::string& peer) {
  std::string p = peer;
  const size_t scheme = p.find(':');
  if (scheme != std::string::npos &&
      (p.compare(0, 5, "ipv4:") == 0 || p.compare(0, 5, "ipv6:") == 0))
    p = p.substr(scheme + 1);
  if (!p.empty() && p.front() == '[') {
    const size_t close = p.find(']');
    return close == std::string::npos ? p : p.substr(1, close - 1);
  }
  const size_t colon = p.rfind(':');
  if (colon != std::string::npos && p.find(':') == colon) return p.substr(0, colon);
  return p;
}

}  // namespace nerfvins::service
