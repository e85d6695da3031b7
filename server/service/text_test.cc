#include "server/service/text.h"

#include <gtest/gtest.h>

namespace nerfvins::service {
namespace {

TEST(Text, SanitizeEscapesControlCharactersAndCaps) {
  EXPECT_EQ(SanitizeText("plain name-1.0"), "plain name-1.0");
  EXPECT_EQ(SanitizeText("a\nb\r\tc\\d"), "a\\nb\\r\\tc\\\\d");
  EXPECT_EQ(SanitizeText(std::string("x\0y", 3)), "x\\x00y");
  EXPECT_EQ(SanitizeText("\xc3\xa9"), "\\xc3\\xa9");  // printable ASCII only
  const std::string big(1 << 20, 'm');
  const std::string cut = SanitizeText(big);
  EXPECT_EQ(cut, std::string(kMaxEchoedBytes, 'm') + "...(1048576 bytes)");
  EXPECT_EQ(SanitizeText("abcdef", 3), "abc...(6 bytes)");
}

TEST(Text, ScrubPathsRemovesServerPaths) {
  EXPECT_EQ(ScrubPaths("cannot read '/etc/nerfvins/tls/server.key'"),
            "cannot read '<server path>'");
  EXPECT_EQ(ScrubPaths("dlopen /opt/nerfvins/lib/x.so: missing"), "dlopen <server path>: missing");
  EXPECT_EQ(ScrubPaths("preset (no /srv/presets/turbo.yaml; presets: a)"),
            "preset (no <server path>; presets: a)");
  // Not paths: units, and words with slashes inside.
  EXPECT_EQ(ScrubPaths("speed 3 m/s above 0.2 m/s"), "speed 3 m/s above 0.2 m/s");
  EXPECT_EQ(ScrubPaths("read/write and and/or"), "read/write and and/or");
  EXPECT_EQ(ScrubPaths("a / b"), "a / b");
}

TEST(Text, LogRateLimiterAllowsABurstThenCounts) {
  const auto t0 = LogRateLimiter::Clock::now();
  LogRateLimiter lim(3, 10.0);
  int allowed = 0;
  for (int i = 0; i < 5000; ++i) allowed += lim.Allow(nullptr, t0);
  EXPECT_EQ(allowed, 3);
  EXPECT_EQ(lim.total_suppressed(), 4997);
  int64_t suppressed = 0;
  EXPECT_FALSE(lim.Allow(&suppressed, t0 + std::chrono::seconds(5)));
  EXPECT_TRUE(lim.Allow(&suppressed, t0 + std::chrono::seconds(11)));
  EXPECT_EQ(suppressed, 4998);  // reported with the next line that is written
}

}  // namespace
}  // namespace nerfvins::service
