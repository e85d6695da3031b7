#include <gtest/gtest.h>

#include <fstream>
#include <map>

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

// T_cam_imu of the AR-table D455 as printed in the Kalibr file.
Mat4 D455TCamImu() {
  Mat4 T;
  T << 0.9999654398038452, 0.007342326779113337, -0.003899927610975742, -0.027534314618518095,
      -0.0073452195116216765, 0.9999727585590525, -0.0007279355223411334, -0.0030587146933711722,
      0.0038944766308488753, 0.0007565561891287445, 0.9999921303062861, -0.023605118842939803, 0.0,
      0.0, 0.0, 1.0;
  return T;
}

void ExpectD455(const CameraCalibration& c) {
  const Camera& cam = c.camera;
  EXPECT_EQ(cam.width(), 848);
  EXPECT_EQ(cam.height(), 480);
  EXPECT_EQ(cam.model(), DistortionModel::kRadtan);
  EXPECT_EQ(cam.fx(), 416.85223429743274);
  EXPECT_EQ(cam.fy(), 414.92069080087543);
  EXPECT_EQ(cam.cx(), 421.02459311003213);
  EXPECT_EQ(cam.cy(), 237.76180565241077);
  EXPECT_EQ(cam.distortion(), Vec4(-0.045761895748285604, 0.03423951132164367,
                                   -0.00040139057556727315, 0.000431371425853453));
  EXPECT_EQ(c.time_offset_s, 0.002524377913673846);
  EXPECT_EQ(c.topic, "/d455/color/image_raw");
  // T_imu_cam is the inverse of the file's T_cam_imu.
  EXPECT_MATRIX_NEAR(c.T_imu_cam.inverse().matrix(), D455TCamImu(), 1e-12);
  const Mat3 R = D455TCamImu().block<3, 3>(0, 0);
  const Vec3 t = D455TCamImu().block<3, 1>(0, 3);
  EXPECT_MATRIX_NEAR(c.T_imu_cam.p(), -R.transpose() * t, 1e-12);
  // The camera sits ~3.6 cm from the IMU.
  EXPECT_NEAR(c.T_imu_cam.p().norm(), 0.0364, 5e-4);
}

TEST(KalibrCamchain, ReadsRawKalibrD455) {
  NV_REQUIRE_SHARED(path, "data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml");
  auto calib = ReadKalibrCamchain(path);
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  ExpectD455(*calib);
}

TEST(KalibrCamchain, ReadsOpenVinsLayoutWithYamlDirective) {
  NV_REQUIRE_SHARED(path, "data/calib/ar_table_d455/kalibr_imucam_chain.yaml");
  auto calib = ReadKalibrCamchain(path, "cam0");
  ASSERT_TRUE(calib.ok()) << calib.status().ToString();
  ExpectD455(*calib);
}

TEST(KalibrCamchain, ReadsEurocWithTImuCamAndTwoCameras) {
  NV_REQUIRE_SHARED(path, "data/calib/euroc/kalibr_imucam_chain.yaml");
  auto cam0 = ReadKalibrCamchain(path, "cam0");
  ASSERT_TRUE(cam0.ok()) << cam0.status().ToString();
  EXPECT_EQ(cam0->camera.width(), 752);
  EXPECT_EQ(cam0->camera.fx(), 458.654);
  EXPECT_EQ(cam0->camera.distortion()[0], -0.28340811);
  EXPECT_EQ(cam0->time_offset_s, 0.0) << "no timeshift_cam_imu in the file";
  Mat4 T_imu_cam;
  T_imu_cam << 0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975, 0.999557249008,
      0.0149672133247, 0.025715529948, -0.064676986768, -0.0257744366974, 0.00375618835797,
      0.999660727178, 0.00981073058949, 0.0, 0.0, 0.0, 1.0;
  EXPECT_MATRIX_NEAR(cam0->T_imu_cam.matrix(), T_imu_cam, 1e-9);
  const Mat3 R = cam0->T_imu_cam.R();
  EXPECT_MATRIX_NEAR(R.transpose() * R, Mat3::Identity(), 1e-14) << "re-orthonormalized";

  auto cam1 = ReadKalibrCamchain(path, "cam1");
  ASSERT_TRUE(cam1.ok()) << cam1.status().ToString();
  EXPECT_EQ(cam1->camera.cx(), 379.999);
  EXPECT_EQ(cam1->topic, "/cam1/image_raw");
  // Stereo baseline of the VI-sensor: ~11 cm.
  EXPECT_NEAR((cam0->T_imu_cam.p() - cam1->T_imu_cam.p()).norm(), 0.110, 2e-3);

  auto cam2 = ReadKalibrCamchain(path, "cam2");
  ASSERT_FALSE(cam2.ok());
  EXPECT_TRUE(Contains(cam2.status().message(), path + ": cam2: missing camera"))
      << cam2.status().message();
  EXPECT_TRUE(Contains(cam2.status().message(), "cam0, cam1")) << cam2.status().message();
}

TEST(KalibrImu, ReadsD455AndEurocImuChains) {
  NV_REQUIRE_SHARED(d455, "data/calib/ar_table_d455/kalibr_imu_chain.yaml");
  NV_REQUIRE_SHARED(euroc, "data/calib/euroc/kalibr_imu_chain.yaml");
  auto a = ReadKalibrImu(d455);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->accel_noise_density, 0.00207649074);
  EXPECT_EQ(a->accel_random_walk, 0.00041327852);
  EXPECT_EQ(a->gyro_noise_density, 0.00020544166);
  EXPECT_EQ(a->gyro_random_walk, 1.110622e-05);
  EXPECT_EQ(a->rate_hz, 400.0);
  auto b = ReadKalibrImu(euroc);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->accel_noise_density, 2.0e-3);
  EXPECT_EQ(b->accel_random_walk, 3.0e-3);
  EXPECT_EQ(b->gyro_noise_density, 1.6968e-04);
  EXPECT_EQ(b->gyro_random_walk, 1.9393e-05);
  EXPECT_EQ(b->rate_hz, 200.0);
}

TEST(KalibrImu, ReadsFlatKalibrInputLayout) {
  const std::string dir = testkit::MakeTempDir("imu");
  const std::string path = WriteText(dir, "imu.yaml",
                                     "rostopic: /imu0\n"
                                     "update_rate: 200.0\n"
                                     "accelerometer_noise_density: 0.01\n"
                                     "accelerometer_random_walk: 0.0002\n"
                                     "gyroscope_noise_density: 0.005\n"
                                     "gyroscope_random_walk: 4.0e-06\n");
  auto n = ReadKalibrImu(path);
  ASSERT_TRUE(n.ok()) << n.status().ToString();
  EXPECT_EQ(n->accel_noise_density, 0.01);
  EXPECT_EQ(n->gyro_random_walk, 4.0e-06);
  EXPECT_EQ(n->rate_hz, 200.0);
}

TEST(KalibrCamchain, WriterRoundTripsEveryModel) {
  const std::string dir = testkit::MakeTempDir("camchain");
  const Vec4 radtan(-0.045761895748285604, 0.03423951132164367, -0.00040139057556727315,
                    0.000431371425853453);
  const Vec4 equi(-0.0073, 0.046, -0.044, 0.0078);
  struct Case {
    DistortionModel model;
    Vec4 d;
    std::string topic;
  };
  const std::vector<Case> cases = {{DistortionModel::kRadtan, radtan, "/d455/color/image_raw"},
                                   {DistortionModel::kEquidistant, equi, "/t265/fisheye1"},
                                   {DistortionModel::kNone, Vec4::Zero(), ""},
                                   {DistortionModel::kRadtan, radtan, "cam: \"quoted\" #1"}};
  int i = 0;
  for (const Case& c : cases) {
    CameraCalibration in;
    auto cam = Camera::Create(848, 480, 416.85223429743274, 414.92069080087543, 421.02459311003213,
                              237.76180565241077, c.model, c.d);
    ASSERT_TRUE(cam.ok());
    in.camera = *cam;
    in.T_imu_cam =
        SE3d(D455TCamImu()).inverse() * SE3d(ExpQuat(Vec3(0.1, -0.2, 0.3 * i)), Vec3(0.01, 0, 0));
    in.time_offset_s = -0.0123456789012345 * i;
    in.topic = c.topic;
    const std::string path = dir + "/cam" + std::to_string(i++) + ".yaml";
    ASSERT_TRUE(WriteKalibrCamchain(path, in).ok());
    auto out = ReadKalibrCamchain(path);
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    EXPECT_EQ(out->camera.width(), 848);
    EXPECT_EQ(out->camera.height(), 480);
    EXPECT_EQ(out->camera.model(), c.model);
    EXPECT_EQ(out->camera.params(), in.camera.params()) << "intrinsics must read back bit-exactly";
    EXPECT_EQ(out->time_offset_s, in.time_offset_s);
    EXPECT_EQ(out->topic, in.topic);
    EXPECT_MATRIX_NEAR(out->T_imu_cam.matrix(), in.T_imu_cam.matrix(), 1e-15);
  }
}

TEST(KalibrImu, WriterRoundTrips) {
  const std::string dir = testkit::MakeTempDir("imu_rt");
  ImuNoise in;
  in.accel_noise_density = 0.00207649074;
  in.accel_random_walk = 0.00041327852;
  in.gyro_noise_density = 0.00020544166;
  in.gyro_random_walk = 1.110622e-05;
  in.rate_hz = 400.0;
  ASSERT_TRUE(WriteKalibrImu(dir + "/imu.yaml", in, "/d455/imu").ok());
  auto out = ReadKalibrImu(dir + "/imu.yaml");
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_EQ(out->accel_noise_density, in.accel_noise_density);
  EXPECT_EQ(out->accel_random_walk, in.accel_random_walk);
  EXPECT_EQ(out->gyro_noise_density, in.gyro_noise_density);
  EXPECT_EQ(out->gyro_random_walk, in.gyro_random_walk);
  EXPECT_EQ(out->rate_hz, in.rate_hz);

  in.rate_hz = 0.0;
  const Status bad = WriteKalibrImu(dir + "/bad.yaml", in);
  EXPECT_FALSE(bad.ok());
  EXPECT_TRUE(Contains(bad.message(), "update_rate")) << bad.message();
}

TEST(KalibrCamchain, WriterRejectsInvalidCalibration) {
  const std::string dir = testkit::MakeTempDir("bad_writer");
  CameraCalibration c;  // default camera: 0x0
  const Status s = WriteKalibrCamchain(dir + "/c.yaml", c);
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "camera.width")) << s.message();
}

TEST(KalibrCamchain, MissingFileIsNotFound) {
  auto r = ReadKalibrCamchain("/nonexistent/dir/camchain.yaml");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), "/nonexistent/dir/camchain.yaml"))
      << r.status().message();
  auto i = ReadKalibrImu("/nonexistent/imu.yaml");
  ASSERT_FALSE(i.ok());
  EXPECT_EQ(i.status().code(), StatusCode::kNotFound);
}

// A valid camchain with one line replaced, for the error cases below. Line
// numbers: 1 "%YAML:1.0", 2 "cam0:", 3..7 T_cam_imu, 8 camera_model,
// 9 distortion_coeffs, 10 distortion_model, 11 intrinsics, 12 resolution,
// 13 rostopic, 14 timeshift_cam_imu.
std::string Camchain(const std::map<int, std::string>& replace) {
  std::vector<std::string> lines = {"%YAML:1.0",
                                    "cam0:",
                                    "  T_cam_imu:",
                                    "  - [1.0, 0.0, 0.0, 0.01]",
                                    "  - [0.0, 1.0, 0.0, 0.02]",
                                    "  - [0.0, 0.0, 1.0, 0.03]",
                                    "  - [0.0, 0.0, 0.0, 1.0]",
                                    "  camera_model: pinhole",
                                    "  distortion_coeffs: [-0.04, 0.03, 0.0001, -0.0002]",
                                    "  distortion_model: radtan",
                                    "  intrinsics: [400.0, 401.0, 320.5, 240.5]",
                                    "  resolution: [640, 480]",
                                    "  rostopic: /cam0/image_raw",
                                    "  timeshift_cam_imu: 0.001"};
  std::string out;
  for (size_t i = 0; i < lines.size(); ++i) {
    auto it = replace.find(static_cast<int>(i) + 1);
    if (it == replace.end()) {
      out += lines[i] + "\n";
    } else if (!it->second.empty()) {
      out += it->second + "\n";
    }
  }
  return out;
}

TEST(KalibrCamchain, BadFilesGiveErrorsNamingFileLineAndKey) {
  const std::string dir = testkit::MakeTempDir("bad");
  {
    const std::string path = WriteText(dir, "ok.yaml", Camchain({}));
    auto ok = ReadKalibrCamchain(path);
    ASSERT_TRUE(ok.ok()) << ok.status().ToString();
    EXPECT_EQ(ok->camera.cx(), 320.5);
    EXPECT_EQ(ok->time_offset_s, 0.001);
    EXPECT_MATRIX_NEAR(ok->T_imu_cam.p(), Vec3(-0.01, -0.02, -0.03), 1e-15);
  }
  struct Case {
    std::string name;
    std::map<int, std::string> replace;  // line -> text ("" deletes the line)
    std::string expected;                // substring of the message after "<path>"
  };
  const std::vector<Case> cases = {
      {"missing_intrinsics", {{11, ""}}, ":2: cam0.intrinsics: missing key"},
      {"missing_distortion_model", {{10, ""}}, ":2: cam0.distortion_model: missing key"},
      {"missing_camera_model", {{8, ""}}, ":2: cam0.camera_model: missing key"},
      {"missing_resolution", {{12, ""}}, ":2: cam0.resolution: missing key"},
      {"missing_extrinsics",
       {{3, ""}, {4, ""}, {5, ""}, {6, ""}, {7, ""}},
       ":2: cam0.T_cam_imu: missing key (or T_imu_cam)"},
      {"intrinsics_3",
       {{11, "  intrinsics: [400.0, 401.0, 320.5]"}},
       ":11: cam0.intrinsics: expected 4 numbers, got 3"},
      {"intrinsics_text",
       {{11, "  intrinsics: [400.0, 401.0, abc, 240.5]"}},
       ":11: cam0.intrinsics[2]: expected a number, got 'abc'"},
      {"intrinsics_scalar",
       {{11, "  intrinsics: 400"}},
       ":11: cam0.intrinsics: expected a list of numbers, got '400'"},
      {"intrinsics_nan",
       {{11, "  intrinsics: [.nan, 401.0, 320.5, 240.5]"}},
       ":11: cam0.intrinsics[0]: must be finite"},
      {"negative_focal",
       {{11, "  intrinsics: [-400.0, 401.0, 320.5, 240.5]"}},
       ":11: cam0.intrinsics: camera.fx must be finite and > 0, got -400"},
      {"zero_width",
       {{12, "  resolution: [0, 480]"}},
       ":12: cam0.resolution: camera.width must be > 0, got 0"},
      {"float_resolution",
       {{12, "  resolution: [640.5, 480]"}},
       ":12: cam0.resolution[0]: expected an integer, got '640.5'"},
      {"distortion_3",
       {{9, "  distortion_coeffs: [-0.04, 0.03, 0.0001]"}},
       ":9: cam0.distortion_coeffs: expected 4 numbers for distortion model 'radtan', got 3"},
      {"unknown_distortion",
       {{10, "  distortion_model: fov"}},
       ":10: cam0.distortion_model: unknown distortion model 'fov'"},
      {"omni",
       {{8, "  camera_model: omni"}},
       ":8: cam0.camera_model: unsupported camera model 'omni'"},
      {"bad_rotation",
       {{4, "  - [1.0, 0.5, 0.0, 0.01]"}},
       ":3: cam0.T_cam_imu: rotation block is not a rotation"},
      {"reflection",
       {{6, "  - [0.0, 0.0, -1.0, 0.03]"}},
       ":3: cam0.T_cam_imu: rotation block is not a rotation"},
      {"bad_last_row",
       {{7, "  - [0.0, 0.0, 1.0, 1.0]"}},
       ":3: cam0.T_cam_imu: last row must be [0, 0, 0, 1]"},
      {"short_row",
       {{5, "  - [0.0, 1.0, 0.0]"}},
       ":5: cam0.T_cam_imu[1]: expected a row of 4 numbers"},
      {"three_rows",
       {{7, ""}},
       ":3: cam0.T_cam_imu: expected 4 rows of 4 numbers, got a list of 3"},
      {"timeshift_text",
       {{14, "  timeshift_cam_imu: soon"}},
       ":14: cam0.timeshift_cam_imu: expected a number, got 'soon'"},
      {"topic_list",
       {{13, "  rostopic: [a, b]"}},
       ":13: cam0.rostopic: expected a string, got a list of 2"},
      {"yaml_syntax", {{11, "  intrinsics: [400.0, 401.0, 320.5, 240.5"}}, ":12: YAML parse error"},
      {"cam_scalar",
       {{2, "cam0: 5"},
        {3, ""},
        {4, ""},
        {5, ""},
        {6, ""},
        {7, ""},
        {8, ""},
        {9, ""},
        {10, ""},
        {11, ""},
        {12, ""},
        {13, ""},
        {14, ""}},
       ":2: cam0: expected a mapping, got '5'"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = WriteText(dir, c.name + ".yaml", Camchain(c.replace));
    auto r = ReadKalibrCamchain(path);
    ASSERT_FALSE(r.ok()) << "accepted:\n" << Camchain(c.replace);
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
    EXPECT_TRUE(Contains(r.status().message(), path + c.expected)) << r.status().message();
  }
  {
    const std::string path = WriteText(dir, "empty.yaml", "");
    auto r = ReadKalibrCamchain(path);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().message(), path + ": file is empty");
    const std::string only_directive = WriteText(dir, "directive.yaml", "%YAML:1.0\n\n");
    EXPECT_FALSE(ReadKalibrCamchain(only_directive).ok());
    const std::string list = WriteText(dir, "list.yaml", "- 1\n- 2\n");
    auto l = ReadKalibrCamchain(list);
    ASSERT_FALSE(l.ok());
    EXPECT_TRUE(Contains(l.status().message(), "expected a YAML mapping")) << l.status().message();
    auto d = ReadKalibrCamchain(dir);
    ASSERT_FALSE(d.ok());
    EXPECT_TRUE(Contains(d.status().message(), "is a directory")) << d.status().message();
  }
}

TEST(KalibrCamchain, NoneModelAcceptsEmptyOrMissingCoefficients) {
  const std::string dir = testkit::MakeTempDir("none");
  for (const std::string& coeffs : {std::string("  distortion_coeffs: []"), std::string(""),
                                    std::string("  distortion_coeffs: [0, 0, 0, 0]")}) {
    const std::string path =
        WriteText(dir, "none.yaml", Camchain({{9, coeffs}, {10, "  distortion_model: none"}}));
    auto r = ReadKalibrCamchain(path);
    ASSERT_TRUE(r.ok()) << coeffs << ": " << r.status().ToString();
    EXPECT_EQ(r->camera.model(), DistortionModel::kNone);
  }
  const std::string path =
      WriteText(dir, "none_bad.yaml", Camchain({{10, "  distortion_model: none"}}));
  auto r = ReadKalibrCamchain(path);
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(
      Contains(r.status().message(), ":9: cam0.distortion_coeffs: camera.distortion[0] must be 0"))
      << r.status().message();
}

TEST(KalibrCamchain, InconsistentExtrinsicsAreRejected) {
  const std::string dir = testkit::MakeTempDir("both");
  // Both T_cam_imu (translation 0.01, 0.02, 0.03) and a T_imu_cam that is not its inverse.
  std::string text = Camchain({});
  text +=
      "  T_imu_cam:\n  - [1.0, 0.0, 0.0, 0.01]\n  - [0.0, 1.0, 0.0, 0.02]\n"
      "  - [0.0, 0.0, 1.0, 0.03]\n  - [0.0, 0.0, 0.0, 1.0]\n";
  auto r = ReadKalibrCamchain(WriteText(dir, "both.yaml", text));
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(
      Contains(r.status().message(), ":15: cam0.T_imu_cam: is not the inverse of T_cam_imu"))
      << r.status().message();
}

TEST(KalibrImu, BadFilesGiveErrorsNamingFileLineAndKey) {
  const std::string dir = testkit::MakeTempDir("bad_imu");
  const std::string good =
      "%YAML:1.0\n"
      "imu0:\n"
      "  accelerometer_noise_density: 0.002\n"
      "  accelerometer_random_walk: 0.003\n"
      "  gyroscope_noise_density: 0.00017\n"
      "  gyroscope_random_walk: 0.00002\n"
      "  rostopic: /imu0\n"
      "  update_rate: 200.0\n";
  ASSERT_TRUE(ReadKalibrImu(WriteText(dir, "good.yaml", good)).ok());
  struct Case {
    std::string name, text, expected;
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  const std::vector<Case> cases = {
      {"missing_rate", replace("  update_rate: 200.0\n", ""), ":2: imu0.update_rate: missing key"},
      {"missing_gyro", replace("  gyroscope_noise_density: 0.00017\n", ""),
       ":2: imu0.gyroscope_noise_density: missing key"},
      {"text_value", replace("0.003", "three"),
       ":4: imu0.accelerometer_random_walk: expected a number, got 'three'"},
      {"negative", replace("0.00017", "-0.00017"),
       ":5: imu0.gyroscope_noise_density: must be >= 0"},
      {"zero_rate", replace("200.0", "0"), ":8: imu0.update_rate: must be > 0 Hz, got 0"},
      {"list_value", replace("0.002", "[0.002]"),
       ":3: imu0.accelerometer_noise_density: expected a number"},
      {"no_imu0", "imu1:\n  update_rate: 200\n", ": imu0: missing key (top-level keys: imu1)"},
      {"imu0_scalar", "imu0: 3\n", ":1: imu0: expected a mapping, got '3'"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = WriteText(dir, c.name + ".yaml", c.text);
    auto r = ReadKalibrImu(path);
    ASSERT_FALSE(r.ok()) << "accepted:\n" << c.text;
    EXPECT_TRUE(Contains(r.status().message(), path + c.expected)) << r.status().message();
  }
  EXPECT_FALSE(ReadKalibrImu(WriteText(dir, "empty.yaml", "\n\n")).ok());
}

// Every truncation of a real file either parses or fails with a message
// that starts with the file name; none crashes.
TEST(KalibrCamchain, EveryTruncationOfARealFileFailsCleanly) {
  NV_REQUIRE_SHARED(src, "data/calib/ar_table_d455/kalibr_imucam_chain.yaml");
  std::ifstream in(src, std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(text.size(), 500u);
  const std::string dir = testkit::MakeTempDir("trunc");
  // resolution is the last required key: any cut before its closing bracket
  // must fail; later cuts (inside the optional rostopic/timeshift) may parse.
  const size_t required_end = text.find(']', text.find("resolution"));
  ASSERT_NE(required_end, std::string::npos);
  int n_ok = 0;
  for (size_t len = 0; len < text.size(); ++len) {
    const std::string path = WriteText(dir, "t.yaml", text.substr(0, len));
    auto r = ReadKalibrCamchain(path);
    if (r.ok()) {
      ++n_ok;
      EXPECT_GT(len, required_end) << "a cut before the end of resolution parsed";
      EXPECT_EQ(r->camera.fx(), 416.85223429743274);
      continue;
    }
    EXPECT_EQ(r.status().message().rfind(path, 0), 0u) << len << ": " << r.status().message();
  }
  EXPECT_GT(n_ok, 0);
}

}  // namespace
}  // namespace nerfvins
