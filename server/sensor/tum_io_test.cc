#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include "server/sensor/io.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

std::string WriteText(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

bool Contains(const std::string& s, const std::string& sub) {
  return s.find(sub) != std::string::npos;
}

TEST(TumTrajectory, ReadsRealArTableTrajectory) {
  NV_REQUIRE_SHARED(path, "data/trajectories/ar_table_01.txt");
  auto traj = ReadTumTrajectory(path);
  ASSERT_TRUE(traj.ok()) << traj.status().ToString();
  ASSERT_EQ(traj->size(), 8156u);
  const StampedPose& p0 = traj->front();
  EXPECT_EQ(p0.t_s, 1662915732.37496);
  EXPECT_MATRIX_NEAR(p0.T_world_body.p(), Vec3(2.075780, 0.574562, 1.116060), 1e-15);
  const Quat q = QuatFromXYZW(-0.424290, -0.670103, 0.553623, 0.253852);
  EXPECT_LT(p0.T_world_body.q().angularDistance(q), 1e-12);
  EXPECT_FALSE(p0.cov_rotation.has_value());
  EXPECT_FALSE(p0.cov_position.has_value());
  // 100 Hz motion capture, 1-2 minutes.
  const double duration = traj->back().t_s - traj->front().t_s;
  EXPECT_NEAR((traj->size() - 1) / duration, 100.0, 0.5);
  EXPECT_GT(duration, 60.0);
}

TEST(TumTrajectory, AnyFormatSniffsTumAndAslGroundTruth) {
  NV_REQUIRE_SHARED(tum, "data/trajectories/euroc_V1_01_easy.txt");
  NV_REQUIRE_SHARED(asl, "data/euroc_v1_01_start/mav0/state_groundtruth_estimate0/data.csv");
  auto a = ReadTrajectoryAnyFormat(tum);
  auto b = ReadTrajectoryAnyFormat(asl);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  // The same V1_01 ground truth in two formats (the TUM copy keeps 5 decimals
  // of seconds and 6 of position/quaternion).
  ASSERT_EQ(a->size(), 2895u);
  ASSERT_EQ(b->size(), 2895u);
  for (size_t i = 0; i < a->size(); i += 97) {
    EXPECT_NEAR((*a)[i].t_s, (*b)[i].t_s, 1e-5);
    EXPECT_MATRIX_NEAR((*a)[i].T_world_body.p(), (*b)[i].T_world_body.p(), 1e-5);
    EXPECT_LT((*a)[i].T_world_body.q().angularDistance((*b)[i].T_world_body.q()), 1e-5);
  }
  EXPECT_EQ((*b)[0].t_s, NsToSec(1403715273262142976LL));
  // The TUM reader itself rejects the CSV, and the ASL reader the TUM file.
  EXPECT_FALSE(ReadTumTrajectory(asl).ok());
  EXPECT_FALSE(ReadAslGroundTruthCsv(tum).ok());
}

std::vector<StampedPose> RandomTrajectory(int n, bool with_cov, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> N(0.0, 1.0);
  std::vector<StampedPose> poses;
  for (int i = 0; i < n; ++i) {
    StampedPose p;
    p.t_s = 1662915732.374960123 + 0.01 * i + 1e-9 * (i % 7);
    p.T_world_body =
        SE3d(ExpQuat(Vec3(N(rng), N(rng), N(rng))), Vec3(N(rng), N(rng), N(rng)) * 3.0);
    if (with_cov) {
      Mat3 A, B;
      for (int k = 0; k < 9; ++k) A(k / 3, k % 3) = 1e-2 * N(rng), B(k / 3, k % 3) = 1e-1 * N(rng);
      // Symmetrized exactly: the file stores the upper triangles only.
      const Mat3 CA = A * A.transpose(), CB = B * B.transpose();
      p.cov_rotation = 0.5 * (CA + CA.transpose());
      p.cov_position = 0.5 * (CB + CB.transpose());
    }
    poses.push_back(p);
  }
  return poses;
}

TEST(TumTrajectory, WriterRoundTripsWithAndWithoutCovariance) {
  const std::string dir = testkit::MakeTempDir("tum_rt");
  for (bool with_cov : {false, true}) {
    SCOPED_TRACE(with_cov ? "with covariance" : "poses only");
    const std::vector<StampedPose> in = RandomTrajectory(200, with_cov, 5);
    const std::string path = dir + (with_cov ? "/cov.txt" : "/plain.txt");
    ASSERT_TRUE(WriteTumTrajectory(path, in).ok());
    auto out = ReadTumTrajectory(path);
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    ASSERT_EQ(out->size(), in.size());
    for (size_t i = 0; i < in.size(); ++i) {
      const StampedPose& a = (*out)[i];
      // %.9f of a ~1.66e9 s stamp resolves 1e-9 s, finer than the double's
      // own spacing there (2.4e-7 s): the same double comes back.
      EXPECT_EQ(a.t_s, in[i].t_s);
      EXPECT_EQ(a.T_world_body.p(), in[i].T_world_body.p());
      EXPECT_LT(a.T_world_body.q().angularDistance(in[i].T_world_body.q()), 1e-15);
      ASSERT_EQ(a.cov_rotation.has_value(), with_cov);
      ASSERT_EQ(a.cov_position.has_value(), with_cov);
      if (with_cov) {
        EXPECT_EQ(*a.cov_rotation, *in[i].cov_rotation);
        EXPECT_EQ(*a.cov_position, *in[i].cov_position);
      }
    }
    // Also through the sniffing reader.
    auto any = ReadTrajectoryAnyFormat(path);
    ASSERT_TRUE(any.ok()) << any.status().ToString();
    EXPECT_EQ(any->size(), in.size());
  }
  // Covariance is only written when every pose has it.
  std::vector<StampedPose> mixed = RandomTrajectory(5, true, 6);
  mixed[3].cov_position.reset();
  ASSERT_TRUE(WriteTumTrajectory(dir + "/mixed.txt", mixed).ok());
  auto m = ReadTumTrajectory(dir + "/mixed.txt");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  for (const auto& p : *m) EXPECT_FALSE(p.cov_rotation.has_value());
  // An empty trajectory round-trips (header only).
  ASSERT_TRUE(WriteTumTrajectory(dir + "/empty.txt", {}).ok());
  auto e = ReadTumTrajectory(dir + "/empty.txt");
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_TRUE(e->empty());
}

TEST(TumTrajectory, CovarianceColumnsFollowOvEvalOrder) {
  const std::string dir = testkit::MakeTempDir("tum_cov");
  // orientation xx xy xz yy yz zz = 1..6, position = 11..16.
  const std::string path = WriteText(dir, "cov.txt",
                                     "# ov_eval\n"
                                     "1.5 1 2 3 0 0 0 1  1 2 3 4 5 6  11 12 13 14 15 16\n");
  auto t = ReadTumTrajectory(path);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->size(), 1u);
  Mat3 R, P;
  R << 1, 2, 3, 2, 4, 5, 3, 5, 6;
  P << 11, 12, 13, 12, 14, 15, 13, 15, 16;
  EXPECT_EQ(*t->front().cov_rotation, R);
  EXPECT_EQ(*t->front().cov_position, P);
  EXPECT_EQ(t->front().T_world_body.p(), Vec3(1, 2, 3));
  EXPECT_TRUE(t->front().T_world_body.q().isApprox(Quat::Identity()));
  // The writer puts them back in the same order.
  ASSERT_TRUE(WriteTumTrajectory(dir + "/out.txt", *t).ok());
  std::ifstream in(dir + "/out.txt");
  std::string header, line;
  std::getline(in, header);
  std::getline(in, line);
  EXPECT_EQ(line, "1.500000000 1 2 3 0 0 0 1 1 2 3 4 5 6 11 12 13 14 15 16");
}

TEST(TumTrajectory, ToleratesCommentsTabsAndCrlf) {
  const std::string dir = testkit::MakeTempDir("tum_fmt");
  const std::string path =
      WriteText(dir, "t.txt",
                "# timestamp tx ty tz qx qy qz qw\r\n"
                "\r\n"
                "1.0\t0 0 0\t0 0 0 1\r\n"
                "  2.0 1 1 1 0 0 0.7071067811865476 0.7071067811865476  # a comment\r\n"
                "3.0 2 2 2 0 0 0 -1");
  auto t = ReadTumTrajectory(path);
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_EQ(t->size(), 3u);
  EXPECT_NEAR(AngularDistance((*t)[1].T_world_body.q(), Quat::Identity()), M_PI / 2, 1e-12);
  EXPECT_EQ((*t)[2].t_s, 3.0);
  // Comment-only TUM files are valid and empty.
  auto c = ReadTumTrajectory(WriteText(dir, "c.txt", "# nothing yet\n"));
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_TRUE(c->empty());
}

TEST(TumTrajectory, BadFilesGiveErrorsNamingLineAndColumn) {
  const std::string dir = testkit::MakeTempDir("tum_bad");
  const std::string ok1 = "# t tx ty tz qx qy qz qw\n1.0 0 0 0 0 0 0 1\n";
  struct Case {
    std::string name, body, expected;
  };
  const std::vector<Case> cases = {
      {"truncated", ok1 + "2.0 0 0 0 0 0 0\n",
       ":3: expected 8 columns (t tx ty tz qx qy qz qw) or 20"},
      {"nine", ok1 + "2.0 0 0 0 0 0 0 1 5\n", ":3: expected 8 columns"},
      {"cov_short", ok1 + "2.0 0 0 0 0 0 0 1 1 0 0 1 0 1 1 0 0 1 0\n", ":3: expected 8 columns"},
      {"text", ok1 + "2.0 0 0 zero 0 0 0 1\n", ":3: tz: expected a number, got 'zero'"},
      {"nan", ok1 + "2.0 0 0 0 0 0 nan 1\n", ":3: qz: non-finite value 'nan'"},
      {"inf_time", ok1 + "inf 0 0 0 0 0 0 1\n", ":3: t: non-finite value 'inf'"},
      {"comma_separated", ok1 + "2.0,0,0,0,0,0,0,1\n", ":3: expected 8 columns"},
      {"duplicate", ok1 + "1.0 0 0 0 0 0 0 1\n",
       ":3: t: 1.000000000 is a duplicate of the time 1.000000000 of line 2"},
      {"backwards", ok1 + "0.5 0 0 0 0 0 0 1\n",
       ":3: t: 0.500000000 is before the time 1.000000000 of line 2"},
      {"bad_quat", ok1 + "2.0 0 0 0 0 0 0 0.5\n",
       ":3: qx: quaternion (qx, qy, qz, qw) has norm 0.5, not 1"},
      {"negative_variance", ok1 + "2.0 0 0 0 0 0 0 1 1 0 0 1 0 1 1 0 0 -1 0 1\n",
       ":3: cov_pos_yy: variance must be >= 0, got -1"},
      {"nan_cov", ok1 + "2.0 0 0 0 0 0 0 1 1 0 0 1 nan 1 1 0 0 1 0 1\n",
       ":3: cov_rot_yz: non-finite value 'nan'"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = WriteText(dir, c.name + ".txt", c.body);
    auto r = ReadTumTrajectory(path);
    ASSERT_FALSE(r.ok()) << "accepted:\n" << c.body;
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(r.status().message(), path + c.expected)) << r.status().message();
  }
  const std::string empty = WriteText(dir, "empty.txt", "");
  auto e = ReadTumTrajectory(empty);
  ASSERT_FALSE(e.ok());
  EXPECT_TRUE(Contains(e.status().message(), empty + ": file is empty")) << e.status().message();
  EXPECT_FALSE(ReadTrajectoryAnyFormat(empty).ok());
  auto m = ReadTrajectoryAnyFormat(dir + "/missing.txt");
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(m.status().message(), dir + "/missing.txt")) << m.status().message();

  std::vector<StampedPose> neg = RandomTrajectory(2, true, 10);
  (*neg[1].cov_position)(2, 2) = -1e-3;
  const Status sn = WriteTumTrajectory(dir + "/neg.txt", neg);
  ASSERT_FALSE(sn.ok());
  EXPECT_TRUE(Contains(sn.message(), "poses[1]: covariance")) << sn.message();

  std::vector<StampedPose> bad = RandomTrajectory(3, false, 9);
  bad[2].t_s = bad[1].t_s;
  const Status s = WriteTumTrajectory(dir + "/w.txt", bad);
  ASSERT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "poses[2]")) << s.message();
}

}  // namespace
TEST(Sim3dText, ParsesTumOrderWithOptionalScaleAndRefusesBadInput) {
  const Sim3d I = ParseSim3dText(" identity ").value();
  EXPECT_EQ(I.scale(), 1.0);
  EXPECT_EQ(I.p(), Vec3::Zero());
  // 90 deg about z: qz = qw = sqrt(1/2).
  const Sim3d T = ParseSim3dText("1 2 3 0 0 0.7071067811865476 0.7071067811865476 2").value();
  EXPECT_DOUBLE_EQ(T.scale(), 2.0);
  EXPECT_EQ(T.p(), Vec3(1, 2, 3));
  EXPECT_NEAR((T.R() * Vec3::UnitX() - Vec3::UnitY()).norm(), 0, 1e-12);
  EXPECT_EQ(ParseSim3dText("1 2 3 0 0 0 1").value().scale(), 1.0) << "no scale: 1";
  for (const char* bad : {"", "1 2 3", "1 2 3 0 0 0 1 1 9", "1 2 3 0 0 0 1 x", "1 2 3 0 0 0 2",
                          "1 2 3 0 0 0 1 0", "1 2 3 0 0 0 1 -1", "nan 2 3 0 0 0 1"}) {
    const Result<Sim3d> r = ParseSim3dText(bad);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << "'" << bad << "'";
  }
  EXPECT_NE(ParseSim3dText("1 2 3 0 0 0 2").status().message().find("not unit"), std::string::npos);
}

TEST(Sim3dText, ReadsTheFirstPoseLineOfAFile) {
  const std::string dir = testkit::MakeTempDir("sim3d_arg");
  std::ofstream(dir + "/T.txt") << "# T_map_world\n\n4 5 6 0 0 0 1\n7 8 9 0 0 0 1\n";
  const Result<Sim3d> T = ReadSim3dArgument(dir + "/T.txt");
  ASSERT_TRUE(T.ok()) << T.status().ToString();
  EXPECT_EQ(T->p(), Vec3(4, 5, 6));
  std::ofstream(dir + "/bad.txt") << "# x\n1 2 3\n";
  const Result<Sim3d> bad = ReadSim3dArgument(dir + "/bad.txt");
  EXPECT_NE(bad.status().message().find("bad.txt:2:"), std::string::npos) << bad.status().message();
  EXPECT_TRUE(ReadSim3dArgument("0 0 0 0 0 0 1").ok()) << "not a file: the text itself";
}

}  // namespace nerfvins
