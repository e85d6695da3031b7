#include "server/service/text.h"

#include <algorithm>
#include <cctype>
#include <cstdio>

namespace nerfvins::service {

std::string SanitizeText(std::string_view s, size_t max_bytes) {
  const std::string_view head = s.substr(0, std::min(s.size(), max_bytes));
  std::string out;
  out.reserve(head.size() + 16);
  for (const char ch : head) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c < 0x20 || c >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\x%02x", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  if (head.size() < s.size()) out += "...(" + std::to_string(s.size()) + " bytes)";
  return out;
}

std::string ScrubPaths(const std::string& message) {
  std::string out;
  out.reserve(message.size());
  size_t i = 0;
  auto path_char = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '/' || c == '_' || c == '-' ||
           c == '.' || c == '+' || c == '~';
  };
  while (i < message.size()) {
    const char c = message[i];
    const bool at_start =
        i == 0 || std::string_view(" '\"(=,[").find(message[i - 1]) != std::string_view::npos;
    if (c == '/' && at_start && i + 1 < message.size() && path_char(message[i + 1]) &&
        message[i + 1] != '/') {
      size_t j = i + 1;
      while (j < message.size() && path_char(message[j])) ++j;
      // "/x" alone (e.g. "m /s") is not a path; a path has a second component
      // or an extension-like dot.
      const std::string_view p(message.data() + i, j - i);
      if (p.find('/', 1) != std::string_view::npos || p.find('.') != std::string_view::npos) {
        out += "<server path>";
        i = j;
        continue;
      }
    }
    out += c;
    ++i;
  }
  return out;
}

LogRateLimiter::LogRateLimiter(int burst, double period_s)
    : burst_(std::max(1, burst)),
      rate_per_s_(period_s > 0 ? 1.0 / period_s : 1e9),
      tokens_(std::max(1, burst)),
      last_(Clock::now()) {}

bool LogRateLimiter::Allow(int64_t* suppressed, Clock::time_point now) {
  std::lock_guard<std::mutex> lk(mu_);
  const double dt = std::chrono::duration<double>(now - last_).count();
  if (dt > 0) {
    tokens_ = std::min(burst_, tokens_ + dt * rate_per_s_);
    last_ = now;
  }
  if (tokens_ >= 1.0) {
    tokens_ -= 1.0;
    if (suppressed) *suppressed = suppressed_since_;
    suppressed_since_ = 0;
    return true;
  }
  ++suppressed_since_;
  ++suppressed_total_;
  return false;
}

int64_t LogRateLimiter::total_suppressed() const {
  std::lock_guard<std::mutex> lk(mu_);
  return suppressed_total_;
}

}  // namespace nerfvins::service
