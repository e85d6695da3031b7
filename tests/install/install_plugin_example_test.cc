// The installed package as its users see it. The ctest fixture
// install_sdk_example_build (install_and_build_example.cmake) has run
// `cmake --install` of this build into a temporary prefix and built and
// installed examples/plugin_minimal out of tree against it with
// find_package(NerfVins), and built examples/client_minimal against the
// installed client library (find_package(NerfVins COMPONENTS client)); its
// scratch folder comes in $NERFVINS_TEST_INSTALL_WORK.
// These tests then check the installed tree, run the installed tools, run the
// example clients against the installed server on loopback, and load the
// example's plugins from <prefix>/lib/nerfvins/plugins through the ABI
// contract kit and the real plugin host.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "server/plugin_host/conversions.h"
#include "server/plugin_host/plugin_host.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

namespace fs = std::filesystem;

/// The fixture's scratch folder (prefix/, example-build/, client-build/); empty
/// (and a test failure) when the test runs without the fixture.
std::string WorkDir() {
  const char* p = std::getenv("NERFVINS_TEST_INSTALL_WORK");
  if (p == nullptr || *p == '\0') {
    ADD_FAILURE() << "NERFVINS_TEST_INSTALL_WORK is not set: run this test through ctest "
                     "(ctest -L install), whose fixture installs the build and the examples";
    return "";
  }
  return p;
}

/// The prefix the fixture installed into.
std::string Prefix() {
  const std::string w = WorkDir();
  return w.empty() ? "" : w + "/prefix";
}

std::string PluginDir() { return Prefix() + "/lib/nerfvins/plugins"; }

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

CommandResult RunCommand(const std::string& command) {
  CommandResult r;
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  size_t n = 0;
  while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = ::pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

/// A host that searches only the installed plugin folder.
PluginHost InstalledHost() {
  PluginHostOptions o;
  o.search_dirs = {PluginDir()};
  o.use_env_path = false;
  o.use_default_dir = false;
  return PluginHost(o);
}

constexpr int kW = 80, kH = 60;

/// Pinhole 80x60, f = 40 px, principal point at the image centre.
Camera TestCamera(DistortionModel model = DistortionModel::kNone,
                  const Vec4& distortion = Vec4::Zero()) {
  return *Camera::Create(kW, kH, 40.0, 40.0, 39.5, 29.5, model, distortion);
}

/// Camera at (x, y, height) looking straight down at the floor: camera z =
/// map -z, camera x = map x, camera y = map -y (R_map_cam = diag(1, -1, -1)).
SE3d LookingDown(double x, double y, double height) {
  Mat3 R = Mat3::Zero();
  R(0, 0) = 1;
  R(1, 1) = -1;
  R(2, 2) = -1;
  return SE3d(R, Vec3(x, y, height));
}

std::array<uint8_t, 3> Pixel(const cv::Mat& rgb, int u, int v) {
  const cv::Vec3b p = rgb.at<cv::Vec3b>(v, u);
  return {p[0], p[1], p[2]};
}

constexpr std::array<uint8_t, 3> kColorA{230, 230, 230};  // the plugin's defaults
constexpr std::array<uint8_t, 3> kColorB{40, 40, 40};
constexpr std::array<uint8_t, 3> kBackground{90, 140, 200};

// ---------------------------------------------------------------------------
// The installed tree
// ---------------------------------------------------------------------------

TEST(InstallTree, HoldsToolsPluginsSdkPackageProtoClientAndPresets) {
  const std::string p = Prefix();
  ASSERT_FALSE(p.empty());
  for (const char* rel :
       {"bin/nerfvins-server", "bin/nerfvins-client", "bin/nerfvins-run", "bin/nerfvins-sim",
        "bin/nerfvins-eval", "bin/nerfvins-map", "bin/nerfvins-nerf",
        "lib/nerfvins/plugins/libnerfvins_renderer_mesh.so",
        "lib/nerfvins/plugins/libnerfvins_renderer_keyframe.so",
        "lib/nerfvins/plugins/libnerfvins_renderer_nerf.so",
        "lib/nerfvins/plugins/libnerfvins_descriptor_orb.so", "include/nerfvins/plugin_abi.h",
        "include/nerfvins/plugin_helpers.hpp",
        "include/nerfvins/generated/nerfvins/v1/localization.pb.h",
        "include/nerfvins/generated/nerfvins/v1/localization.grpc.pb.h", "lib/libnerfvins_proto.a",
        // The client library and the static libraries it links.
        "include/nerfvins/client.h", "include/nerfvins/client_proto.h",
        "include/nerfvins/sdk/sensor_types.h", "lib/libnerfvins_client.a",
        "lib/libnerfvins_service_convert.a", "lib/libnerfvins_sensor.a",
        "lib/cmake/NerfVins/NerfVinsConfig.cmake", "lib/cmake/NerfVins/NerfVinsConfigVersion.cmake",
        "lib/cmake/NerfVins/NerfVinsTargets.cmake", "lib/cmake/NerfVins/NerfVinsProtoTargets.cmake",
        "lib/cmake/NerfVins/NerfVinsClientTargets.cmake",
        "lib/cmake/NerfVins/NerfVinsPluginHelpers.cmake",
        "share/nerfvins/proto/nerfvins/v1/localization.proto", "share/nerfvins/config/server.yaml",
        "share/nerfvins/config/estimator/ar_table.yaml",
        // Installed by the out-of-tree example into the same prefix.
        "lib/nerfvins/plugins/libnerfvins_renderer_checker.so",
        "lib/nerfvins/plugins/libnerfvins_descriptor_patch.so"}) {
    EXPECT_TRUE(fs::is_regular_file(p + "/" + rel)) << "missing in the install tree: " << rel;
  }
  // Test-only plugins (plugins/testing) are never installed.
  EXPECT_FALSE(fs::exists(p + "/lib/nerfvins/plugins/libnerfvins_renderer_stub.so"));
  EXPECT_FALSE(fs::exists(p + "/lib/nerfvins/plugins/libnerfvins_descriptor_testgrid.so"));
}

TEST(InstallTree, InstalledHeadersIncludeOnlyInstalledHeaders) {
  // Every quoted include of an installed header (the generated API aside) names a header
  // of the prefix: nothing from server/, tools/ or the build tree leaks into the public API.
  const std::string inc = Prefix() + "/include";
  ASSERT_FALSE(Prefix().empty());
  int headers = 0;
  for (const auto& e : fs::recursive_directory_iterator(inc + "/nerfvins")) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), inc).string();
    if (rel.rfind("nerfvins/generated/", 0) == 0) continue;
    ++headers;
    std::ifstream in(e.path());
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
      const size_t at = line.find("#include \"");
      if (at == std::string::npos) continue;
      const size_t begin = at + 10, end = line.find('"', begin);
      ASSERT_NE(end, std::string::npos) << rel << ":" << n << ": " << line;
      const std::string target = line.substr(begin, end - begin);
      const bool installed = fs::is_regular_file(inc + "/" + target) ||
                             fs::is_regular_file(inc + "/nerfvins/generated/" + target);
      EXPECT_TRUE(installed) << rel << ":" << n << " includes \"" << target
                             << "\", which is not installed";
    }
  }
  EXPECT_GE(headers, 8);  // plugin_abi.h, plugin_helpers.hpp, sdk/*.h, client.h, client_proto.h
}

TEST(InstallTree, InstalledToolsFindTheInstalledPlugins) {
  const std::string p = Prefix();
  ASSERT_FALSE(p.empty());
  // nerfvins-map resolves the renderer first; for an unknown name it lists the
  // plugin path it searched and the renderers found there. With no
  // NERFVINS_PLUGIN_PATH that is only the default, <bin>/../lib/nerfvins/plugins.
  const std::string empty = testkit::MakeTempDir("install_tools");
  const CommandResult r =
      RunCommand("env -u NERFVINS_PLUGIN_PATH '" + p + "/bin/nerfvins-map' build --dataset '" +
                 empty + "' --renderer no_such_renderer --out '" + empty + "/map'");
  EXPECT_TRUE(Contains(r.output, "(" + fs::weakly_canonical(PluginDir()).string() + ")"))
      << r.output;
  const size_t at = r.output.find("available renderers: ");
  ASSERT_NE(at, std::string::npos) << r.output;
  const std::string available = r.output.substr(at, r.output.find('\n', at) - at);
  for (const char* name : {"checker", "keyframe", "mesh", "nerf"})
    EXPECT_TRUE(Contains(available, std::string(" ") + name)) << name << " not in: " << available;
}

TEST(InstallTree, InstalledServerAcceptsTheInstalledPresets) {
  const std::string p = Prefix();
  ASSERT_FALSE(p.empty());
  // server.yaml names its estimator presets relative to its own folder.
  const CommandResult r = RunCommand("'" + p + "/bin/nerfvins-server' --config '" + p +
                                     "/share/nerfvins/config/server.yaml' --check-config");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "is valid")) << r.output;
}

/// A child process (the installed server), sent SIGTERM and reaped on scope exit.
class ChildProcess {
 public:
  explicit ChildProcess(const std::vector<std::string>& argv) {
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    // The child sees no NERFVINS_PLUGIN_PATH: only the installed default folder.
    std::vector<std::string> env_storage;
    for (char** e = environ; *e != nullptr; ++e)
      if (std::string(*e).rfind("NERFVINS_PLUGIN_PATH=", 0) != 0) env_storage.push_back(*e);
    std::vector<char*> env;
    for (auto& e : env_storage) env.push_back(e.data());
    env.push_back(nullptr);
    if (::posix_spawn(&pid_, args[0], nullptr, nullptr, args.data(), env.data()) != 0) pid_ = -1;
  }
  ~ChildProcess() {
    if (pid_ > 0) Stop();
  }
  pid_t pid() const { return pid_; }
  /// SIGTERM, then the exit code (-1 if it did not exit normally).
  int Stop() {
    if (pid_ <= 0) return -1;
    ::kill(pid_, SIGTERM);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  pid_t pid_ = -1;
};

/// The installed server with the installed server.yaml on a free loopback port;
/// its port is empty (and a test failure) when it did not come up.
struct InstalledServer {
  std::string port;
  std::unique_ptr<ChildProcess> process;
};

InstalledServer StartInstalledServer(const std::string& name) {
  InstalledServer s;
  const std::string p = Prefix();
  const std::string port_file = testkit::MakeTempDir(name) + "/port";
  s.process = std::make_unique<ChildProcess>(std::vector<std::string>{
      p + "/bin/nerfvins-server", "--config", p + "/share/nerfvins/config/server.yaml", "--listen",
      "127.0.0.1:0", "--port-file", port_file, "--log-level", "warn"});
  if (s.process->pid() <= 0) {
    ADD_FAILURE() << "cannot start " << p << "/bin/nerfvins-server";
    return s;
  }
  for (int i = 0; i < 300 && s.port.empty(); ++i) {  // up to 30 s on a loaded machine
    std::ifstream in(port_file);
    if (!(in >> s.port)) s.port.clear();
    if (s.port.empty()) ::usleep(100 * 1000);
  }
  if (s.port.empty()) ADD_FAILURE() << "the installed server wrote no port file " << port_file;
  return s;
}

TEST(InstallTree, ExampleClientQueriesTheInstalledServer) {
  ASSERT_FALSE(Prefix().empty());
  const std::string client = WorkDir() + "/client-build/nerfvins-example-status";
  ASSERT_TRUE(fs::is_regular_file(client)) << client;
  InstalledServer server = StartInstalledServer("install_server");
  ASSERT_FALSE(server.port.empty());

  const CommandResult r = RunCommand("'" + client + "' --timeout 20 127.0.0.1:" + server.port);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "sessions 0/16")) << r.output;
  // The server's plugin host lists the installed plugins, the example's included.
  const std::string dir_prefix = " " + fs::weakly_canonical(PluginDir()).string() + "/";
  EXPECT_TRUE(Contains(r.output, "renderer checker 1.0.0 (ABI 1.0)" + dir_prefix +
                                     "libnerfvins_renderer_checker.so"))
      << r.output;
  EXPECT_TRUE(Contains(r.output, "descriptor patch 1.0.0 (ABI 1.0)" + dir_prefix +
                                     "libnerfvins_descriptor_patch.so"))
      << r.output;
  EXPECT_TRUE(Contains(r.output, "renderer mesh ")) << r.output;
  EXPECT_TRUE(Contains(r.output, "0 maps:")) << r.output;
  EXPECT_EQ(server.process->Stop(), 0) << "the server did not shut down cleanly on SIGTERM";

  // Bad arguments and an unreachable server are reported, not crashed on.
  const CommandResult usage = RunCommand("'" + client + "'");
  EXPECT_EQ(usage.exit_code, 2) << usage.output;
  EXPECT_TRUE(Contains(usage.output, "HOST:PORT is required")) << usage.output;
  const CommandResult down = RunCommand("'" + client + "' --timeout 1 127.0.0.1:" + server.port);
  EXPECT_EQ(down.exit_code, 1) << down.output;
  EXPECT_TRUE(Contains(down.output, "Connect failed: UNAVAILABLE")) << down.output;
}

TEST(InstallTree, ExampleClientStreamsASessionToTheInstalledServer) {
  ASSERT_FALSE(Prefix().empty());
  const std::string client = WorkDir() + "/client-build/nerfvins-example-stream";
  ASSERT_TRUE(fs::is_regular_file(client)) << client;
  const CommandResult help = RunCommand("'" + client + "' --help");
  EXPECT_EQ(help.exit_code, 0) << help.output;
  EXPECT_TRUE(Contains(help.output, "usage: nerfvins-example-stream")) << help.output;
  const CommandResult bad = RunCommand("'" + client + "' --seconds -1 127.0.0.1:1");
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_TRUE(Contains(bad.output, "--seconds must be a number in (0, 60]")) << bad.output;

  InstalledServer server = StartInstalledServer("install_server_stream");
  ASSERT_FALSE(server.port.empty());
  // 2 s at 10 Hz, lossless: 19 frames (the last one needs an IMU sample after it), and a
  // pose for each, tracking from the given initial state, with the device kept at rest.
  const CommandResult r =
      RunCommand("'" + client + "' --timeout 20 --seconds 2 127.0.0.1:" + server.port);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "(preset ar_table, server ")) << r.output;
  EXPECT_TRUE(Contains(r.output, "19 frames sent, 19 poses received (19 tracking)")) << r.output;
  EXPECT_TRUE(Contains(r.output, "session ended (done): 19 frames processed, 0 dropped"))
      << r.output;
  // The last pose: at rest 1.2 m up (within 5 cm; the prior's and the ZUPT's noise).
  const size_t at = r.output.find("last pose at (");
  ASSERT_NE(at, std::string::npos) << r.output;
  double x = NAN, y = NAN, z = NAN;
  ASSERT_EQ(std::sscanf(r.output.c_str() + at, "last pose at (%lf, %lf, %lf)", &x, &y, &z), 3)
      << r.output;
  EXPECT_NEAR(x, 0.0, 0.05) << r.output;
  EXPECT_NEAR(y, 0.0, 0.05) << r.output;
  EXPECT_NEAR(z, 1.2, 0.05) << r.output;
  EXPECT_EQ(server.process->Stop(), 0) << "the server did not shut down cleanly on SIGTERM";
}

// ---------------------------------------------------------------------------
// The example plugins against the ABI contract kit
// ---------------------------------------------------------------------------

TEST(ExamplePlugins, CheckerRendererKeepsTheAbiContract) {
  ASSERT_FALSE(Prefix().empty());
  testkit::RendererContractOptions o;
  o.valid_config_yaml = "square_size: 0.5\n";
  o.invalid_config_yamls.push_back("square_size: -1\n");
  o.invalid_config_yamls.push_back("color_a: [1, 2]\n");
  o.camera = ToNvCamera(TestCamera());
  const SE3d T = LookingDown(0.1, 0.2, 2.0);
  o.pose = {T.q().x(), T.q().y(), T.q().z(), T.q().w(), T.p().x(), T.p().y(), T.p().z()};
  o.expects_depth = true;
  testkit::ExpectRendererContract(PluginDir() + "/libnerfvins_renderer_checker.so", "checker", o);
}

TEST(ExamplePlugins, PatchDescriptorKeepsTheAbiContract) {
  ASSERT_FALSE(Prefix().empty());
  testkit::DescriptorContractOptions o;
  o.valid_config_yaml = "step: 10\n";
  o.invalid_config_yamls.push_back("step: 2\n");
  o.invalid_config_yamls.push_back("min_contrast: -1\n");
  testkit::ExpectDescriptorContract(PluginDir() + "/libnerfvins_descriptor_patch.so", "patch", o);
}

// ---------------------------------------------------------------------------
// The example plugins through the plugin host (as the server and tools load them)
// ---------------------------------------------------------------------------

TEST(ExamplePlugins, HostFindsThemByNameInTheInstalledFolder) {
  ASSERT_FALSE(Prefix().empty());
  const PluginHost host = InstalledHost();
  auto renderer = host.Load(PluginKind::kRenderer, "checker");
  ASSERT_TRUE(renderer.ok()) << renderer.status().message();
  EXPECT_EQ((*renderer)->info().name, "checker");
  EXPECT_EQ((*renderer)->info().version, "1.0.0");
  EXPECT_TRUE((*renderer)->info().has_build_map);
  EXPECT_EQ(fs::weakly_canonical(fs::path((*renderer)->info().path).parent_path()),
            fs::weakly_canonical(PluginDir()));
  auto descriptor = host.Load(PluginKind::kDescriptor, "patch");
  ASSERT_TRUE(descriptor.ok()) << descriptor.status().message();
  EXPECT_EQ((*descriptor)->info().name, "patch");
  // The installed production plugins load from the same folder.
  for (const char* name : {"mesh", "keyframe", "nerf"}) {
    auto lib = host.Load(PluginKind::kRenderer, name);
    EXPECT_TRUE(lib.ok()) << name << ": " << lib.status().message();
  }
}

TEST(ExamplePlugins, CheckerRendersTheFloorSeenFromAbove) {
  ASSERT_FALSE(Prefix().empty());
  auto r = InstalledHost().CreateRenderer("checker", "square_size: 1.0\nplane_z: 0.0\n");
  ASSERT_TRUE(r.ok()) << r.status().message();
  // From 2 m above (0.5, 0.5): the image spans x in [0.5 +- 2 * 40 / 40] = [-1.5, 2.5] m.
  const SE3d T = LookingDown(0.5, 0.5, 2.0);
  auto view = (*r)->Render(T, TestCamera());
  ASSERT_TRUE(view.ok()) << view.status().message();
  ASSERT_EQ(view->rgb.type(), CV_8UC3);
  ASSERT_EQ(view->rgb.cols, kW);
  ASSERT_EQ(view->rgb.rows, kH);
  ASSERT_EQ(view->depth.type(), CV_32FC1);
  // A plane parallel to the image: z-depth 2 m everywhere.
  double max_err = 0;
  for (int v = 0; v < kH; ++v)
    for (int u = 0; u < kW; ++u)
      max_err = std::max(max_err, std::abs(view->depth.at<float>(v, u) - 2.0));
  EXPECT_LT(max_err, 1e-5);
  // Pixel (u, v) sees map x = 0.5 + 2 (u - 39.5) / 40, y = 0.5 - 2 (v - 29.5) / 40.
  // u = 40, v = 30 -> (0.525, 0.475): square (0, 0), even -> colour a.
  EXPECT_EQ(Pixel(view->rgb, 40, 30), kColorA);
  // u = 60 -> x = 1.525: square (1, 0), odd -> colour b.
  EXPECT_EQ(Pixel(view->rgb, 60, 30), kColorB);
  // v = 50 -> y = -0.525: square (1, -1), even -> colour a; (0, -1) odd -> colour b.
  EXPECT_EQ(Pixel(view->rgb, 60, 50), kColorA);
  EXPECT_EQ(Pixel(view->rgb, 40, 50), kColorB);
  EXPECT_TRUE(view->T_map_rendered.p().isApprox(T.p()));
  EXPECT_NEAR(std::abs(view->T_map_rendered.q().dot(T.q())), 1.0, 1e-12);

  // Looking up at the sky (camera z = map +z): background, no depth.
  Mat3 up = Mat3::Identity();
  auto sky = (*r)->Render(SE3d(up, Vec3(0, 0, 2.0)), TestCamera());
  ASSERT_TRUE(sky.ok()) << sky.status().message();
  EXPECT_EQ(Pixel(sky->rgb, 40, 30), kBackground);
  EXPECT_TRUE(std::isnan(sky->depth.at<float>(30, 40)));

  // A distorted camera is rendered as its ideal pinhole, and says so.
  auto d = (*r)->Render(T, TestCamera(DistortionModel::kRadtan, Vec4(-0.1, 0.01, 0, 0)));
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_EQ(d->camera.model(), DistortionModel::kNone);
  EXPECT_DOUBLE_EQ(d->camera.fx(), 40.0);
}

TEST(ExamplePlugins, CheckerRejectsBadConfigWithTheKeyNamed) {
  ASSERT_FALSE(Prefix().empty());
  const PluginHost host = InstalledHost();
  auto bad = host.CreateRenderer("checker", "square_size: -0.5\n");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument) << bad.status().message();
  EXPECT_TRUE(Contains(bad.status().message(), "square_size must be > 0"))
      << bad.status().message();
  auto unknown = host.CreateRenderer("checker", "colour_a: [1, 2, 3]\n");
  ASSERT_FALSE(unknown.ok());
  EXPECT_TRUE(Contains(unknown.status().message(), "unknown key 'colour_a'"))
      << unknown.status().message();
  auto r = host.CreateRenderer("checker", "");
  ASSERT_TRUE(r.ok()) << r.status().message();
  const Status s = (*r)->Configure("color_b: [0, 0, 256]\n");
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "color_b[2] must be an integer in [0, 255]")) << s.message();
  const Status missing = (*r)->LoadMap("/nonexistent/nerfvins/map");
  EXPECT_EQ(missing.code(), StatusCode::kNotFound) << missing.message();
}

TEST(ExamplePlugins, CheckerBuildMapWritesTheModelThatLoadMapReads) {
  ASSERT_FALSE(Prefix().empty());
  const PluginHost host = InstalledHost();
  const std::string map_dir = testkit::MakeTempDir("install_checker_map");
  BuildMapRequest req;
  req.map_dir = map_dir;
  req.config_yaml = "square_size: 0.5\ncolor_a: [255, 0, 0]\n";
  int calls = 0;
  req.progress = [&](double, const std::string&) {
    ++calls;
    return true;
  };
  auto metrics = host.BuildMap("checker", req);
  ASSERT_TRUE(metrics.ok()) << metrics.status().message();
  EXPECT_TRUE(Contains(*metrics, "checker_square_size: 0.5")) << *metrics;
  EXPECT_GE(calls, 2);
  EXPECT_TRUE(fs::is_regular_file(map_dir + "/checker.yaml"));

  auto r = host.CreateRenderer("checker", "");  // defaults: 0.25 m squares, grey
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_TRUE((*r)->LoadMap(map_dir).ok());
  auto view = (*r)->Render(LookingDown(0.5, 0.5, 2.0), TestCamera());
  ASSERT_TRUE(view.ok()) << view.status().message();
  // u = 40 -> x = 0.525: with 0.5 m squares, square (1, 0) -> odd -> colour b;
  // u = 32 -> x = 0.125: square (0, 0) -> colour a = red from the model.
  EXPECT_EQ(Pixel(view->rgb, 40, 30), kColorB);
  EXPECT_EQ(Pixel(view->rgb, 32, 30), (std::array<uint8_t, 3>{255, 0, 0}));
  // The example reads map.yaml with the installed SDK (static library): the
  // same message as the server and the tools give for a bad map.yaml.
  std::ofstream(map_dir + "/map.yaml") << "renderer: {name: checker}\ncolour: red\n";
  const Status bad_yaml = (*r)->LoadMap(map_dir);
  EXPECT_EQ(bad_yaml.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(bad_yaml.message(), map_dir + "/map.yaml: colour: unknown key"))
      << bad_yaml.message();
  // map.yaml's model_file names the model.
  fs::rename(map_dir + "/checker.yaml", map_dir + "/floor.yaml");
  std::ofstream(map_dir + "/map.yaml", std::ios::trunc)
      << "renderer: {name: checker}\nmodel_file: floor.yaml\n";
  ASSERT_TRUE((*r)->Configure("color_a: [0, 0, 9]\n").ok());
  ASSERT_TRUE((*r)->LoadMap(map_dir).ok());
  view = (*r)->Render(LookingDown(0.5, 0.5, 2.0), TestCamera());
  ASSERT_TRUE(view.ok()) << view.status().message();
  EXPECT_EQ(Pixel(view->rgb, 32, 30), (std::array<uint8_t, 3>{255, 0, 0})) << "from floor.yaml";

  // Cancelling through the progress callback is reported as CANCELLED.
  req.progress = [](double, const std::string&) { return false; };
  auto cancelled = host.BuildMap("checker", req);
  ASSERT_FALSE(cancelled.ok());
  EXPECT_EQ(cancelled.status().code(), StatusCode::kCancelled) << cancelled.status().message();
}

TEST(ExamplePlugins, PatchDescriptorsFollowTheImageContent) {
  ASSERT_FALSE(Prefix().empty());
  auto d = InstalledHost().CreateDescriptor("patch", "step: 8\n");
  ASSERT_TRUE(d.ok()) << d.status().message();
  // A deterministic random-block texture and the same texture shifted right by
  // one grid step (8 px): the grid keypoint at (x, y) of `a` sees the patch of
  // (x + 8, y) in `b`, so their descriptors must be identical.
  cv::Mat a(96, 128, CV_8UC1);
  cv::RNG rng(7);
  for (int by = 0; by < a.rows; by += 4)
    for (int bx = 0; bx < a.cols; bx += 4)
      a(cv::Rect(bx, by, 4, 4)).setTo(cv::Scalar(rng.uniform(0, 256)));
  cv::Mat b(a.size(), CV_8UC1, cv::Scalar(0));
  a(cv::Rect(0, 0, a.cols - 8, a.rows)).copyTo(b(cv::Rect(8, 0, a.cols - 8, a.rows)));

  auto fa = (*d)->DetectAndDescribe(a);
  auto fb = (*d)->DetectAndDescribe(b);
  ASSERT_TRUE(fa.ok()) << fa.status().message();
  ASSERT_TRUE(fb.ok()) << fb.status().message();
  ASSERT_GT(fa->keypoints.size(), 50u);
  ASSERT_EQ(fa->descriptors.type(), CV_32F);
  ASSERT_EQ(fa->descriptors.cols, 64);
  EXPECT_EQ(fa->norm_type, cv::NORM_L2);
  int compared = 0;
  for (size_t i = 0; i < fa->keypoints.size(); ++i) {
    const cv::Point2f pa = fa->keypoints[i].pt;
    EXPECT_NEAR(cv::norm(fa->descriptors.row(static_cast<int>(i))), 1.0, 1e-5);
    for (size_t j = 0; j < fb->keypoints.size(); ++j) {
      const cv::Point2f pb = fb->keypoints[j].pt;
      if (pb.x == pa.x + 8 && pb.y == pa.y) {
        EXPECT_LT(cv::norm(fa->descriptors.row(static_cast<int>(i)),
                           fb->descriptors.row(static_cast<int>(j)), cv::NORM_L2),
                  1e-5)
            << "keypoint " << pa;
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 40);
  // An affine brightness change b' = 0.5 b + 60 leaves the descriptors unchanged up to the
  // 8-bit rounding: the grid (12, 20, ...) is aligned with the 4x4 blocks, so a patch's 8x8
  // cells are block values, |c - mean| = 8 * response, and a rounding error e per cell
  // (|e| <= 0.5, |e|_2 <= 4) moves the unit descriptor by at most 2 |e|_2 / (4 * response).
  cv::Mat brighter;
  a.convertTo(brighter, CV_8UC1, 0.5, 60);
  auto fc = (*d)->DetectAndDescribe(brighter);
  ASSERT_TRUE(fc.ok()) << fc.status().message();
  int matched = 0;
  for (size_t i = 0; i < fa->keypoints.size(); ++i) {
    for (size_t j = 0; j < fc->keypoints.size(); ++j) {
      if (fc->keypoints[j].pt != fa->keypoints[i].pt) continue;
      const double bound = 2.0 / fa->keypoints[i].response + 1e-5;
      EXPECT_LE(cv::norm(fa->descriptors.row(static_cast<int>(i)),
                         fc->descriptors.row(static_cast<int>(j)), cv::NORM_L2),
                bound)
          << "keypoint " << fa->keypoints[i].pt << " response " << fa->keypoints[i].response;
      ++matched;
    }
  }
  EXPECT_EQ(matched, static_cast<int>(fa->keypoints.size()));
  // max_features and bad config.
  auto few = (*d)->DetectAndDescribe(a, cv::Mat(), 5);
  ASSERT_TRUE(few.ok());
  EXPECT_EQ(few->keypoints.size(), 5u);
  const Status s = (*d)->Configure("step: 1000\n");
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(Contains(s.message(), "step must be in [4, 256], got 1000")) << s.message();
}

}  // namespace
}  // namespace nerfvins
