// Client text in logs and messages, and rate-limited logging (issue 17).
//
// Everything a client sends as text (client name, map id, preset name, end
// reason, values in overrides) goes through SanitizeText before it is logged
// or echoed: capped in length and with control characters escaped, so a
// 1 MiB map id cannot make a 1 MiB log line (or a status message too large
// for the HTTP/2 trailers) and a newline cannot forge a log line.
// Messages sent to clients go through ScrubPaths, so they never reveal the
// server's file system layout.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>

namespace nerfvins::service {

/// Client strings are cut to this many bytes in logs and messages.
constexpr size_t kMaxEchoedBytes = 96;

/// `s` cut to `max_bytes` bytes (a cut one ends in "...(N bytes)"); bytes
/// below 0x20, 0x7f and above are written as \n, \r, \t or \xNN, and a
/// backslash as \\. The result is printable ASCII.
std::string SanitizeText(std::string_view s, size_t max_bytes = kMaxEchoedBytes);

/// Absolute paths in `message` (a '/' at the start or after a space, quote,
/// '(' or '=', followed by more path characters) replaced by "<server path>".
std::string ScrubPaths(const std::string& message);

/// A token bucket for log lines: `burst` lines at once, then one every
/// `period_s`. Thread-safe.
class LogRateLimiter {
 public:
  using Clock = std::chrono::steady_clock;
  LogRateLimiter(int burst, double period_s);

  /// true: log this event; *suppressed (if not null) is the number of events
  /// refused since the last one allowed (to append "(N more suppressed)").
  bool Allow(int64_t* suppressed = nullptr, Clock::time_point now = Clock::now());
  /// Events refused so far in total.
  int64_t total_suppressed() const;

 private:
  const double burst_;
  const double rate_per_s_;
  mutable std::mutex mu_;
  double tokens_;
  Clock::time_point last_;
  int64_t suppressed_since_ = 0;
  int64_t suppressed_total_ = 0;
};

}  // namespace nerfvins::service
