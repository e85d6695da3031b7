#include "server/service/auth.h"

#include <cctype>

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

}  // namespace nerfvins::service
