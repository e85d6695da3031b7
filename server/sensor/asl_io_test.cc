#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

namespace fs = std::filesystem;

std::string WriteText(const std::string& dir, const std::string& name, const std::string& text) {
  const fs::path path = fs::path(dir) / name;
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << text;
  return path.string();
}

bool Contains(const std::string& s, const std::string& sub) {
  return s.find(sub) != std::string::npos;
}

TEST(GroundTruthPoseAt, InterpolatesBetweenStatesAndRefusesOutsideTheRange) {
  std::vector<GroundTruthState> gt(2);
  gt[0].t_ns = 1000;
  gt[0].T_world_imu = SE3d(Quat::Identity(), Vec3(0, 0, 0));
  gt[1].t_ns = 2000;
  gt[1].T_world_imu = SE3d(Quat(Eigen::AngleAxisd(0.4, Vec3::UnitZ())), Vec3(1, -2, 4));
  EXPECT_FALSE(GroundTruthPoseAt({}, 1500).has_value());
  EXPECT_FALSE(GroundTruthPoseAt(gt, 999).has_value());
  EXPECT_FALSE(GroundTruthPoseAt(gt, 2001).has_value());
  const std::optional<SE3d> end = GroundTruthPoseAt(gt, 2000);
  ASSERT_TRUE(end.has_value());
  EXPECT_LT((end->p() - Vec3(1, -2, 4)).norm(), 1e-12);
  const std::optional<SE3d> quarter = GroundTruthPoseAt(gt, 1250);
  ASSERT_TRUE(quarter.has_value());
  EXPECT_LT((quarter->p() - Vec3(0.25, -0.5, 1.0)).norm(), 1e-12);
  EXPECT_NEAR(quarter->q().angularDistance(Quat::Identity()), 0.1, 1e-12);
}

TEST(AslDataset, ReadsRealEurocExcerpt) {
  NV_REQUIRE_SHARED(dir, "data/euroc_v1_01_start");
  auto ds = ReadAslDataset(dir);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(fs::path(ds->root), fs::absolute(dir).lexically_normal());

  // cam0: 95 frames at 20 Hz, absolute paths into mav0/cam0/data/.
  ASSERT_EQ(ds->cam0.size(), 95u);
  EXPECT_EQ(ds->cam0.front().t_ns, 1403715273262142976LL);
  EXPECT_EQ(ds->cam0.back().t_ns, 1403715277962142976LL);
  EXPECT_TRUE(fs::path(ds->cam0.front().path).is_absolute());
  EXPECT_EQ(fs::path(ds->cam0.front().path).filename(), "1403715273262142976.png");
  EXPECT_EQ(fs::path(ds->cam0.front().path).parent_path().filename(), "data");
  EXPECT_TRUE(fs::is_regular_file(ds->cam0.back().path));
  EXPECT_NEAR(NsToSec(ds->cam0.back().t_ns - ds->cam0.front().t_ns) / 94.0, 0.05, 1e-6);

  // imu0: the whole V1_01 IMU file at ~200 Hz.
  ASSERT_EQ(ds->imu.size(), 29120u);
  const ImuSample& s0 = ds->imu.front();
  EXPECT_EQ(s0.t_ns, 1403715273262142976LL);
  EXPECT_EQ(s0.gyro, Vec3(-0.0020943951023931952, 0.017453292519943295, 0.07749261878854824));
  EXPECT_EQ(s0.accel, Vec3(9.0874956666666655, 0.13075533333333333, -3.6938381666666662));
  std::vector<int64_t> dts;
  for (size_t i = 1; i < ds->imu.size(); ++i) dts.push_back(ds->imu[i].t_ns - ds->imu[i - 1].t_ns);
  std::nth_element(dts.begin(), dts.begin() + dts.size() / 2, dts.end());
  EXPECT_NEAR(1e9 / static_cast<double>(dts[dts.size() / 2]), 200.0, 0.1);
  const double mean_rate =
      (ds->imu.size() - 1) / NsToSec(ds->imu.back().t_ns - ds->imu.front().t_ns);
  EXPECT_NEAR(mean_rate, 200.0, 1.0);
  // The MAV sits still: gravity magnitude in the accelerometer.
  EXPECT_NEAR(s0.accel.norm(), 9.81, 0.1);

  // Ground truth, w-first quaternions.
  ASSERT_EQ(ds->groundtruth.size(), 2895u);
  const GroundTruthState& g = ds->groundtruth.front();
  EXPECT_EQ(g.t_ns, 1403715273262142976LL);
  EXPECT_MATRIX_NEAR(g.T_world_imu.p(), Vec3(0.878895, 2.1834, 0.948427), 1e-15);
  const Quat q_file(0.069433, -0.824237, -0.106942, -0.551702);  // w, x, y, z
  EXPECT_LT(g.T_world_imu.q().angularDistance(q_file.normalized()), 1e-12);
  EXPECT_NEAR(g.T_world_imu.q().w(), 0.069433, 1e-5);
  EXPECT_MATRIX_NEAR(g.v_world_imu, Vec3(0.00157587, 0.00179383, -0.00231615), 1e-15);
  EXPECT_MATRIX_NEAR(g.bias_gyro, Vec3(-0.00224703, 0.0215352, 0.0770299), 1e-15);
  EXPECT_MATRIX_NEAR(g.bias_accel, Vec3(-0.0180115, 0.0659796, 0.0309774), 1e-15);
}

TEST(AslDataset, AcceptsMav0ItselfAndSkipsGroundTruthOnRequest) {
  NV_REQUIRE_SHARED(dir, "data/euroc_v1_01_start");
  AslReadOptions opts;
  opts.read_groundtruth = false;
  opts.check_images_exist = false;
  auto ds = ReadAslDataset(dir + "/mav0/", opts);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  EXPECT_EQ(fs::path(ds->root), fs::absolute(dir).lexically_normal());
  EXPECT_EQ(ds->cam0.size(), 95u);
  EXPECT_TRUE(ds->groundtruth.empty());
}

TEST(AslDataset, MissingFoldersAndImagesAreNotFound) {
  const std::string dir = testkit::MakeTempDir("asl_missing");
  auto r = ReadAslDataset(dir + "/nope");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), dir + "/nope")) << r.status().message();

  auto no_mav0 = ReadAslDataset(dir);
  ASSERT_FALSE(no_mav0.ok());
  EXPECT_EQ(no_mav0.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(no_mav0.status().message(), "mav0")) << no_mav0.status().message();

  // A dataset whose second image is missing.
  ASSERT_TRUE(WriteAslImuCsv(dir + "/mav0/imu0/data.csv", {ImuSample{}}).ok());
  ASSERT_TRUE(WriteAslCameraCsv(dir + "/mav0/cam0/data.csv", {1000, 2000}).ok());
  WriteText(dir, "mav0/cam0/data/1000.png", "x");
  auto missing_image = ReadAslDataset(dir);
  ASSERT_FALSE(missing_image.ok());
  EXPECT_EQ(missing_image.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(missing_image.status().message(), "mav0/cam0/data.csv:3: filename: image"))
      << missing_image.status().message();
  EXPECT_TRUE(Contains(missing_image.status().message(), "2000.png"))
      << missing_image.status().message();
  AslReadOptions opts;
  opts.check_images_exist = false;
  auto unchecked = ReadAslDataset(dir, opts);
  ASSERT_TRUE(unchecked.ok()) << unchecked.status().ToString();
  EXPECT_EQ(unchecked->cam0.size(), 2u);
  EXPECT_TRUE(unchecked->groundtruth.empty()) << "no ground-truth file is not an error";

  // A dataset without imu0.
  const std::string no_imu = testkit::MakeTempDir("asl_no_imu");
  ASSERT_TRUE(WriteAslCameraCsv(no_imu + "/mav0/cam0/data.csv", {1000}).ok());
  auto r2 = ReadAslDataset(no_imu);
  ASSERT_FALSE(r2.ok());
  EXPECT_EQ(r2.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r2.status().message(), "mav0/imu0/data.csv")) << r2.status().message();
}

TEST(AslCsv, WritersRoundTripThroughADataset) {
  const std::string dir = testkit::MakeTempDir("asl_rt");
  std::mt19937 rng(3);
  std::normal_distribution<double> N(0.0, 1.0);
  std::vector<ImuSample> imu;
  for (int i = 0; i < 400; ++i) {
    ImuSample s;
    s.t_ns = 1662915732374960000LL + i * 2500000LL;  // 400 Hz
    s.gyro = Vec3(N(rng), N(rng), N(rng)) * 0.3;
    s.accel = Vec3(N(rng), N(rng), 9.81 + N(rng));
    imu.push_back(s);
  }
  std::vector<int64_t> stamps;
  for (int i = 0; i < 30; ++i) stamps.push_back(1662915732374960000LL + i * 33333333LL);
  std::vector<GroundTruthState> gt;
  for (int i = 0; i < 50; ++i) {
    GroundTruthState g;
    g.t_ns = 1662915732374960000LL + i * 10000000LL;
    g.T_world_imu = SE3d(ExpQuat(Vec3(N(rng), N(rng), N(rng))), Vec3(N(rng), N(rng), N(rng)));
    g.v_world_imu = Vec3(N(rng), N(rng), N(rng));
    g.bias_gyro = Vec3(N(rng), N(rng), N(rng)) * 1e-3;
    g.bias_accel = Vec3(N(rng), N(rng), N(rng)) * 1e-2;
    gt.push_back(g);
  }
  ASSERT_TRUE(WriteAslImuCsv(dir + "/mav0/imu0/data.csv", imu).ok());
  ASSERT_TRUE(WriteAslCameraCsv(dir + "/mav0/cam0/data.csv", stamps).ok());
  ASSERT_TRUE(WriteAslGroundTruthCsv(dir + "/mav0/state_groundtruth_estimate0/data.csv", gt).ok());
  for (int64_t t : stamps) WriteText(dir, "mav0/cam0/data/" + std::to_string(t) + ".png", "png");

  auto ds = ReadAslDataset(dir);
  ASSERT_TRUE(ds.ok()) << ds.status().ToString();
  ASSERT_EQ(ds->imu.size(), imu.size());
  for (size_t i = 0; i < imu.size(); ++i) {
    EXPECT_EQ(ds->imu[i].t_ns, imu[i].t_ns);
    EXPECT_EQ(ds->imu[i].gyro, imu[i].gyro) << "bit-exact";
    EXPECT_EQ(ds->imu[i].accel, imu[i].accel) << "bit-exact";
  }
  ASSERT_EQ(ds->cam0.size(), stamps.size());
  for (size_t i = 0; i < stamps.size(); ++i) {
    EXPECT_EQ(ds->cam0[i].t_ns, stamps[i]);
    EXPECT_EQ(ds->cam0[i].path,
              (fs::absolute(dir) / "mav0/cam0/data" / (std::to_string(stamps[i]) + ".png"))
                  .lexically_normal()
                  .string());
  }
  ASSERT_EQ(ds->groundtruth.size(), gt.size());
  for (size_t i = 0; i < gt.size(); ++i) {
    const GroundTruthState& a = ds->groundtruth[i];
    EXPECT_EQ(a.t_ns, gt[i].t_ns);
    EXPECT_EQ(a.T_world_imu.p(), gt[i].T_world_imu.p());
    EXPECT_LT(a.T_world_imu.q().angularDistance(gt[i].T_world_imu.q()), 1e-15);
    EXPECT_EQ(a.v_world_imu, gt[i].v_world_imu);
    EXPECT_EQ(a.bias_gyro, gt[i].bias_gyro);
    EXPECT_EQ(a.bias_accel, gt[i].bias_accel);
  }
  // The header lines are the EuRoC ones.
  std::ifstream in(dir + "/mav0/imu0/data.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header,
            "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
            "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]");
  // Empty vectors write a header-only file that reads back as empty.
  ASSERT_TRUE(WriteAslImuCsv(dir + "/empty.csv", {}).ok());
  auto empty = ReadAslImuCsv(dir + "/empty.csv");
  ASSERT_TRUE(empty.ok()) << empty.status().ToString();
  EXPECT_TRUE(empty->empty());
}

TEST(AslCsv, WritersRejectUnorderedOrNonFiniteData) {
  const std::string dir = testkit::MakeTempDir("asl_bad_write");
  std::vector<ImuSample> imu(3);
  imu[0].t_ns = 10, imu[1].t_ns = 20, imu[2].t_ns = 20;
  Status s = WriteAslImuCsv(dir + "/imu.csv", imu);
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "imu[2]: t_ns 20 is not after 20 of imu[1]")) << s.message();
  imu[2].t_ns = 30;
  imu[1].accel.y() = std::numeric_limits<double>::quiet_NaN();
  s = WriteAslImuCsv(dir + "/imu.csv", imu);
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "imu[1]: non-finite")) << s.message();
  s = WriteAslCameraCsv(dir + "/cam.csv", {5, 4});
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "stamps_ns[1]")) << s.message();
  std::vector<GroundTruthState> gt(1);
  gt[0].bias_gyro.x() = std::numeric_limits<double>::infinity();
  s = WriteAslGroundTruthCsv(dir + "/gt.csv", gt);
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "groundtruth[0]: non-finite")) << s.message();
  // Unwritable path.
  s = WriteAslCameraCsv("/proc/nerfvins_cannot_write_here/data.csv", {1});
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "/proc/nerfvins_cannot_write_here/data.csv")) << s.message();
}

TEST(AslCsv, ToleratesCrlfBlankLinesCommentsAndSpaces) {
  const std::string dir = testkit::MakeTempDir("asl_format");
  const std::string path =
      WriteText(dir, "imu.csv",
                "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad "
                "s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\r\n"
                "\r\n"
                "100, 0.1, 0.2, 0.3, 1, 2, 9.81\r\n"
                "   \r\n"
                "# a comment in the middle\r\n"
                "200,\t-0.1 ,-2e-3,  +0.3,1.5E+0,2,9.81\r\n"
                "300,0,0,0,0,0,0");  // no final newline
  auto imu = ReadAslImuCsv(path);
  ASSERT_TRUE(imu.ok()) << imu.status().ToString();
  ASSERT_EQ(imu->size(), 3u);
  EXPECT_EQ((*imu)[1].t_ns, 200);
  EXPECT_EQ((*imu)[1].gyro, Vec3(-0.1, -2e-3, 0.3));
  EXPECT_EQ((*imu)[1].accel, Vec3(1.5, 2, 9.81));
  EXPECT_EQ((*imu)[2].t_ns, 300);

  const std::string cam =
      WriteText(dir, "cam.csv", "#timestamp [ns],filename\r\n10, a.png\r\n20,sub/b.png\r\n");
  auto frames = ReadAslCameraCsv(cam, dir + "/images");
  ASSERT_TRUE(frames.ok()) << frames.status().ToString();
  ASSERT_EQ(frames->size(), 2u);
  EXPECT_EQ((*frames)[0].path,
            (fs::absolute(dir) / "images" / "a.png").lexically_normal().string());
  EXPECT_EQ((*frames)[1].path,
            (fs::absolute(dir) / "images" / "sub" / "b.png").lexically_normal().string());
}

// Each bad file gives InvalidArgument with "<file>:<line>: <column>: <what>".
TEST(AslCsv, BadFilesGiveErrorsNamingLineAndColumn) {
  const std::string dir = testkit::MakeTempDir("asl_bad");
  const std::string header = "#timestamp [ns],w_x,w_y,w_z,a_x,a_y,a_z\n";
  const std::string ok1 = "100,0.1,0.2,0.3,1,2,9.81\n";
  struct Case {
    std::string name, body, expected;
  };
  const std::vector<Case> cases = {
      {"truncated", ok1 + "200,0.1,0.2,0.3,1,2\n",
       ":3: expected 7 comma-separated columns (timestamp [ns], "
       "w_RS_S_x, w_RS_S_y, w_RS_S_z, a_RS_S_x, a_RS_S_y, a_RS_S_z), "
       "got 6"},
      {"truncated_mid_number", ok1 + "200,0.1,0.", ":3: expected 7 comma-separated columns"},
      {"extra_column", ok1 + "200,0.1,0.2,0.3,1,2,9.81,5\n",
       ":3: expected 7 comma-separated columns"},
      {"trailing_comma", ok1 + "200,0.1,0.2,0.3,1,2,9.81,\n",
       ":3: expected 7 comma-separated columns"},
      {"text_value", ok1 + "200,0.1,abc,0.3,1,2,9.81\n",
       ":3: w_RS_S_y: expected a number, got 'abc'"},
      {"empty_field", ok1 + "200,0.1,0.2,0.3,,2,9.81\n", ":3: a_RS_S_x: expected a number, got ''"},
      {"number_with_junk", ok1 + "200,0.1,0.2,0.3,1,2m,9.81\n",
       ":3: a_RS_S_y: expected a number, got '2m'"},
      {"nan", ok1 + "200,0.1,0.2,nan,1,2,9.81\n", ":3: w_RS_S_z: non-finite value 'nan'"},
      {"inf", ok1 + "200,0.1,0.2,0.3,1,2,-inf\n", ":3: a_RS_S_z: non-finite value '-inf'"},
      {"overflow", ok1 + "200,0.1,0.2,0.3,1e999,2,9.81\n",
       ":3: a_RS_S_x: expected a number, got '1e999'"},
      {"float_stamp", ok1 + "2.5e2,0.1,0.2,0.3,1,2,9.81\n",
       ":3: timestamp [ns]: expected an integer (nanoseconds), got '2.5e2'"},
      {"stamp_overflow", ok1 + "99999999999999999999,0.1,0.2,0.3,1,2,9.81\n",
       ":3: timestamp [ns]: expected an integer"},
      {"duplicate", ok1 + "100,0.1,0.2,0.3,1,2,9.81\n",
       ":3: timestamp [ns]: 100 is a duplicate of the stamp 100 of line 2"},
      {"backwards", ok1 + "300,0,0,0,0,0,0\n\n50,0,0,0,0,0,0\n",
       ":5: timestamp [ns]: 50 is before the stamp 300 of line 3"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = WriteText(dir, c.name + ".csv", header + c.body);
    auto r = ReadAslImuCsv(path);
    ASSERT_FALSE(r.ok()) << "accepted:\n" << c.body;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(r.status().message(), path + c.expected)) << r.status().message();
  }
  for (const std::string& text : {std::string(""), std::string("\n \r\n")}) {
    const std::string path = WriteText(dir, "empty.csv", text);
    auto r = ReadAslImuCsv(path);
    ASSERT_FALSE(r.ok());
    EXPECT_TRUE(Contains(r.status().message(), path + ": file is empty")) << r.status().message();
  }
  auto missing = ReadAslImuCsv(dir + "/missing.csv");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(missing.status().message(), dir + "/missing.csv"))
      << missing.status().message();

  const std::string cam = WriteText(dir, "cam.csv", "#timestamp [ns],filename\n10,a.png\n20,\n");
  auto frames = ReadAslCameraCsv(cam, dir);
  ASSERT_FALSE(frames.ok());
  EXPECT_TRUE(Contains(frames.status().message(), cam + ":3: filename: empty file name"))
      << frames.status().message();
  const std::string cam3 = WriteText(dir, "cam3.csv", "#timestamp [ns],filename\n10,a.png,b.png\n");
  EXPECT_FALSE(ReadAslCameraCsv(cam3, dir).ok());
}

TEST(AslCsv, GroundTruthErrors) {
  const std::string dir = testkit::MakeTempDir("gt_bad");
  const std::string header = "#timestamp, p_RS_R_x [m], ...\n";
  const std::string row = "100,1,2,3,1,0,0,0,0,0,0,0,0,0,0,0,0\n";
  auto ok = ReadAslGroundTruthCsv(WriteText(dir, "ok.csv", header + row));
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_TRUE(ok->front().T_world_imu.q().isApprox(Quat::Identity()));
  struct Case {
    std::string name, body, expected;
  };
  const std::vector<Case> cases = {
      {"short", row + "200,1,2,3,1,0,0,0,0,0,0,0,0,0,0,0\n",
       ":3: expected 17 comma-separated columns"},
      {"zero_quat", row + "200,1,2,3,0,0,0,0,0,0,0,0,0,0,0,0,0\n",
       ":3: q_RS_w: quaternion (q_RS_w, q_RS_x, q_RS_y, q_RS_z) has norm 0, not 1"},
      {"nan_velocity", row + "200,1,2,3,1,0,0,0,0,NaN,0,0,0,0,0,0,0\n",
       ":3: v_RS_R_y: non-finite value 'NaN'"},
      {"text_bias", row + "200,1,2,3,1,0,0,0,0,0,0,0,0,0,0,x,0\n",
       ":3: b_a_RS_S_y: expected a number, got 'x'"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = WriteText(dir, c.name + ".csv", header + c.body);
    auto r = ReadAslGroundTruthCsv(path);
    ASSERT_FALSE(r.ok());
    EXPECT_TRUE(Contains(r.status().message(), path + c.expected)) << r.status().message();
  }
}

// Truncating a real CSV anywhere gives either a shorter valid file or an
// error naming the file and its last line; never a crash.
TEST(AslCsv, TruncatedRealFilesFailCleanly) {
  NV_REQUIRE_SHARED(src, "data/euroc_v1_01_start/mav0/state_groundtruth_estimate0/data.csv");
  std::ifstream in(src, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string dir = testkit::MakeTempDir("trunc");
  std::mt19937 rng(17);
  std::uniform_int_distribution<size_t> cut(0, 20000);
  int n_err = 0;
  for (int i = 0; i < 300; ++i) {
    const size_t len = cut(rng);
    const std::string body = text.substr(0, len);
    const std::string path = WriteText(dir, "gt.csv", body);
    auto r = ReadAslGroundTruthCsv(path);
    if (r.ok()) {
      // A cut exactly at a line end, or inside the last number of a row.
      const int complete_rows = static_cast<int>(std::count(body.begin(), body.end(), '\n')) - 1;
      EXPECT_GE(static_cast<int>(r->size()), std::max(0, complete_rows));
      continue;
    }
    ++n_err;
    const int lines = static_cast<int>(std::count(body.begin(), body.end(), '\n')) + 1;
    EXPECT_EQ(r.status().message().rfind(path, 0), 0u) << r.status().message();
    if (len > 0) {
      EXPECT_TRUE(Contains(r.status().message(), path + ":" + std::to_string(lines) + ": "))
          << len << ": " << r.status().message();
    }
  }
  EXPECT_GT(n_err, 200);
}

}  // namespace
}  // namespace nerfvins
