#include "server/service/auth.h"

#include <gtest/gtest.h>

namespace nerfvins::service {
namespace {

TEST(TokenAuthenticator, DisabledAcceptsAnything) {
  TokenAuthenticator a({});
  EXPECT_FALSE(a.enabled());
  EXPECT_TRUE(a.Check(nullptr).ok());
}

TEST(TokenAuthenticator, ChecksBearerTokens) {
  TokenAuthenticator a({"secret-1", "secret-2"});
  EXPECT_TRUE(a.enabled());
  const std::string ok1 = "Bearer secret-1", ok2 = "bearer secret-2", wrong = "Bearer secret-3",
                    prefix = "Bearer secret-", basic = "Basic secret-1", bare = "secret-1", empty;
  EXPECT_TRUE(a.Check(&ok1).ok());
  EXPECT_TRUE(a.Check(&ok2).ok());
  for (const std::string* bad : {&wrong, &prefix, &basic, &bare, &empty}) {
    Status s = a.Check(bad);
    EXPECT_EQ(s.code(), StatusCode::kUnauthenticated) << *bad;
    EXPECT_EQ(s.message().find("secret"), std::string::npos) << "token echoed: " << s.message();
  }
  Status missing = a.Check(nullptr);
  EXPECT_EQ(missing.code(), StatusCode::kUnauthenticated);
  EXPECT_NE(missing.message().find("missing"), std::string::npos);
  EXPECT_NE(a.Check(&wrong).message().find("invalid bearer token"), std::string::npos);
}

TEST(ConstantTimeEquals, Basics) {
  EXPECT_TRUE(ConstantTimeEquals("", ""));
  EXPECT_TRUE(ConstantTimeEquals("abc", "abc"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abd"));
  EXPECT_FALSE(ConstantTimeEquals("abc", "abcd"));
  EXPECT_FALSE(ConstantTimeEquals("abcd", "abc"));
}

}  // namespace
}  // namespace nerfvins::service
