#include "nerfvins/sdk/sha256.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

TEST(Sha256, FipsTestVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1000000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // Incremental updates across block boundaries give the same digest.
  const std::string msg(1000, 'x');
  for (size_t split : {1u, 55u, 56u, 63u, 64u, 65u, 500u}) {
    Sha256 s;
    s.Update(msg.data(), split);
    s.Update(msg.data() + split, msg.size() - split);
    EXPECT_EQ(s.HexDigest(), Sha256Hex(msg)) << split;
  }
}

TEST(Sha256, Files) {
  const std::string dir = testkit::MakeTempDir("sha");
  std::ofstream(dir + "/f.bin", std::ios::binary) << "abc";
  auto f = Sha256File(dir + "/f.bin");
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(*f, Sha256Hex("abc"));
  // Larger than the 64 KiB read chunk.
  const std::string big(200000, 'q');
  std::ofstream(dir + "/big.bin", std::ios::binary) << big;
  auto b = Sha256File(dir + "/big.bin");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(*b, Sha256Hex(big));
  const auto missing = Sha256File(dir + "/missing");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find(dir + "/missing"), std::string::npos);
}

}  // namespace
}  // namespace nerfvins
