#include "nerfvins/sdk/status.h"

#include <gtest/gtest.h>

namespace nerfvins {
namespace {

Result<int> ParsePositive(int x) {
  if (x <= 0) return InvalidArgumentError("x must be > 0, got " + std::to_string(x));
  return x;
}

Status UsesMacros(int x, int* out) {
  NV_ASSIGN_OR_RETURN(*out, ParsePositive(x));
  NV_RETURN_IF_ERROR(Status::Ok());
  return Status::Ok();
}

TEST(Status, OkAndErrorStrings) {
  EXPECT_TRUE(Status::Ok().ok());
  EXPECT_EQ(Status::Ok().ToString(), "OK");
  const Status s = NotFoundError("map 'lab' not found");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.ToString(), "NOT_FOUND: map 'lab' not found");
  EXPECT_EQ(s.WithContext("session 3").message(), "session 3: map 'lab' not found");
}

TEST(Status, ResultCarriesValueOrError) {
  int v = 0;
  EXPECT_TRUE(UsesMacros(5, &v).ok());
  EXPECT_EQ(v, 5);
  const Status bad = UsesMacros(-2, &v);
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("-2"), std::string::npos);
  // A Result built from an OK status is itself an error, never a silent value.
  Result<int> r{Status::Ok()};
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInternal);
}

TEST(Status, CodesMatchGrpcNumbers) {
  EXPECT_EQ(static_cast<int>(StatusCode::kInvalidArgument), 3);
  EXPECT_EQ(static_cast<int>(StatusCode::kFailedPrecondition), 9);
  EXPECT_EQ(static_cast<int>(StatusCode::kUnauthenticated), 16);
  EXPECT_STREQ(StatusCodeName(StatusCode::kResourceExhausted), "RESOURCE_EXHAUSTED");
}

}  // namespace
}  // namespace nerfvins
