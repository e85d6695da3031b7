#include "plugins/renderer_nerf/model_file.h"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "tests/testkit/testkit.h"

namespace nerfvins::nerf {
namespace {

NerfField SmallField() {
  ModelOptions mo;
  mo.grid.levels = 4;
  mo.grid.log2_table_size = 10;
  mo.grid.max_resolution = 64;
  mo.hidden_width = 16;
  NerfField f;
  f.model = std::move(*NerfModel::Create(mo));
  f.model.Initialize(3);
  f.space = *SceneSpace::Aabb(Vec3(-1, -2, 0), Vec3(3, 2, 2.5));
  f.occupancy = OccupancyGrid(16);
  for (int i = 0; i < f.occupancy.num_cells(); ++i)
    f.occupancy.density()[i] = (i % 7 == 0) ? 10.f : 0.f;
  f.occupancy.Rebuild(1.f);
  f.march.steps_per_diagonal = 512;
  return f;
}

std::vector<char> ReadAll(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
void WriteAll(const std::string& p, const std::vector<char>& d) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(d.data(), d.size());
}

TEST(ModelFile, Crc32OfKnownString) {
  // The standard check value of CRC-32/ISO-HDLC.
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
}

TEST(ModelFile, RoundTrip) {
  const std::string dir = testkit::MakeTempDir("model");
  const std::string path = dir + "/model.nvnerf";
  const NerfField f = SmallField();
  ASSERT_TRUE(SaveField(f, path).ok());
  auto g = LoadField(path);
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  EXPECT_EQ(g->model.grid().params(), f.model.grid().params());
  EXPECT_EQ(g->model.mlp_params(), f.model.mlp_params());
  EXPECT_EQ(g->occupancy.bits(), f.occupancy.bits());
  EXPECT_EQ(g->occupancy.num_occupied(), f.occupancy.num_occupied());
  EXPECT_EQ(g->march.steps_per_diagonal, 512);
  EXPECT_EQ(g->model.options().grid.levels, 4);
  EXPECT_EQ(g->model.options().hidden_width, 16);
  EXPECT_TRUE(g->space.bounds_min().isApprox(f.space.bounds_min()));
  EXPECT_TRUE(g->space.bounds_max().isApprox(f.space.bounds_max()));
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(ModelFile, NdcSpaceRoundTrip) {
  const std::string path = testkit::MakeTempDir("ndc") + "/model.nvnerf";
  NerfField f = SmallField();
  f.space = *SceneSpace::Ndc(SE3d(ExpQuat(Vec3(0.1, -0.2, 0.3)), Vec3(1, 2, 3)), 0.8, 1.5, 2.0);
  ASSERT_TRUE(SaveField(f, path).ok());
  auto g = LoadField(path);
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  ASSERT_TRUE(g->space.is_ndc());
  const Vec3 p(0.3, 0.6, 0.5);
  EXPECT_TRUE(g->space.ModelToMap(p).isApprox(f.space.ModelToMap(p), 1e-9));
}

class ModelFileErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = testkit::MakeTempDir("err") + "/model.nvnerf";
    ASSERT_TRUE(SaveField(SmallField(), path_).ok());
    bytes_ = ReadAll(path_);
  }
  Status Load() { return LoadField(path_).status(); }
  std::string path_;
  std::vector<char> bytes_;
};

TEST_F(ModelFileErrors, Missing) {
  std::filesystem::remove(path_);
  const Status s = Load();
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_NE(s.message().find("cannot open"), std::string::npos) << s.message();
}

TEST_F(ModelFileErrors, Truncated) {
  for (size_t keep : {bytes_.size() - 1, bytes_.size() / 2, size_t(40), size_t(20), size_t(4)}) {
    WriteAll(path_, std::vector<char>(bytes_.begin(), bytes_.begin() + keep));
    const Status s = Load();
    EXPECT_EQ(s.code(), StatusCode::kDataLoss) << keep << ": " << s.ToString();
    if (keep > 32) {
      EXPECT_NE(s.message().find("truncated"), std::string::npos) << s.message();
    }
  }
}

TEST_F(ModelFileErrors, BadMagic) {
  bytes_[0] = 'X';
  WriteAll(path_, bytes_);
  const Status s = Load();
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("bad magic"), std::string::npos) << s.message();
}

TEST_F(ModelFileErrors, WrongVersion) {
  bytes_[8] = 7;  // u32 version at offset 8
  WriteAll(path_, bytes_);
  const Status s = Load();
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("version 7"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("reads version 1"), std::string::npos) << s.message();
}

TEST_F(ModelFileErrors, ChecksumMismatch) {
  bytes_[bytes_.size() - 5] ^= 0x40;  // a bit of the MLP weights
  WriteAll(path_, bytes_);
  const Status s = Load();
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("checksum mismatch"), std::string::npos) << s.message();
}

TEST_F(ModelFileErrors, TrailingBytes) {
  bytes_.push_back(0);
  WriteAll(path_, bytes_);
  const Status s = Load();
  EXPECT_EQ(s.code(), StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("unexpected bytes"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace nerfvins::nerf
