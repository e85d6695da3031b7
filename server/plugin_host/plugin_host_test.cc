// Integration tests of the plugin host against real .so files: the mesh
// renderer and the deliberately broken plugins of plugins/testing.
#include "server/plugin_host/plugin_host.h"

#include <dlfcn.h>
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>

#include "server/plugin_host/conversions.h"
#include "tests/testkit/plugin_contract.h"
#include "tests/testkit/testkit.h"

namespace nerfvins {
namespace {

namespace fs = std::filesystem;

std::string Normal(const std::string& p) { return fs::path(p).lexically_normal().string(); }

PluginHostOptions BuildTree() {
  PluginHostOptions o;
  o.search_dirs = {testkit::PluginDir()};
  o.use_env_path = false;
  o.use_default_dir = false;
  return o;
}

std::string PluginPath(const std::string& file) {
  return Normal(testkit::PluginDir() + "/" + file);
}

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

Camera SmallCamera() {
  return *Camera::Create(64, 48, 50, 50, 31.5, 23.5, DistortionModel::kNone, Vec4::Zero());
}

/// Sets an environment variable for the scope of the object.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = getenv(name)) old_ = old, had_ = true;
    setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() {
    if (had_) {
      setenv(name_, old_.c_str(), 1);
    } else {
      unsetenv(name_);
    }
  }

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

// ---------------------------------------------------------------------------
// Search path
// ---------------------------------------------------------------------------

TEST(PluginHost, SearchPathOrderIsOptionsThenEnvThenExecutableDir) {
  ScopedEnv env("NERFVINS_PLUGIN_PATH", "/env/a::/env/b/");
  PluginHostOptions o;
  o.search_dirs = {"/opt/first", "/opt/second"};
  const std::vector<std::string> dirs = PluginHost(o).SearchPath();
  ASSERT_EQ(dirs.size(), 5u);
  EXPECT_EQ(dirs[0], "/opt/first");
  EXPECT_EQ(dirs[1], "/opt/second");
  EXPECT_EQ(dirs[2], "/env/a");
  EXPECT_EQ(dirs[3], "/env/b");
  // Test binaries live in build/bin, so the default is the build's plugin dir.
  EXPECT_EQ(dirs[4], Normal(testkit::PluginDir()));

  o.use_env_path = false;
  o.use_default_dir = false;
  EXPECT_EQ(PluginHost(o).SearchPath().size(), 2u);
}

TEST(PluginHost, FindsTheMeshRendererByNameOnTheDefaultPath) {
  ScopedEnv env("NERFVINS_PLUGIN_PATH", "");
  PluginHost host;  // default options: the directory next to the executable
  Result<std::string> path = host.Find(PluginKind::kRenderer, "mesh");
  ASSERT_TRUE(path.ok()) << path.status().ToString();
  EXPECT_EQ(*path, PluginPath("libnerfvins_renderer_mesh.so"));
  Result<std::shared_ptr<const PluginLibrary>> lib = host.Load(PluginKind::kRenderer, "mesh");
  ASSERT_TRUE(lib.ok()) << lib.status().ToString();
  const PluginInfo& info = (*lib)->info();
  EXPECT_EQ(info.name, "mesh");
  EXPECT_EQ(info.kind, PluginKind::kRenderer);
  EXPECT_EQ(info.abi_major, static_cast<uint32_t>(NV_ABI_MAJOR));
  EXPECT_TRUE(info.has_build_map);
  EXPECT_FALSE(info.description.empty());
  EXPECT_EQ(info.path, *path);
}

TEST(PluginHost, EnvPathIsSearchedBeforeTheDefault) {
  // Put a copy of the stub renderer in a temp dir named on NERFVINS_PLUGIN_PATH.
  const std::string dir = testkit::MakeTempDir("envdir");
  fs::copy_file(PluginPath("libnerfvins_renderer_stub.so"), dir + "/libnerfvins_renderer_stub.so");
  ScopedEnv env("NERFVINS_PLUGIN_PATH", dir);
  PluginHost host;
  Result<std::string> path = host.Find(PluginKind::kRenderer, "stub");
  ASSERT_TRUE(path.ok());
  EXPECT_EQ(*path, Normal(dir + "/libnerfvins_renderer_stub.so"));

  // ListPlugins: the env copy wins, the build-tree one is reported shadowed.
  const PluginListing listing = host.ListPlugins();
  bool listed = false, shadowed = false;
  for (const auto& p : listing.plugins)
    if (p.name == "stub") {
      listed = true;
      EXPECT_EQ(p.path, *path);
    }
  for (const auto& r : listing.rejected)
    if (r.path == PluginPath("libnerfvins_renderer_stub.so")) {
      shadowed = true;
      EXPECT_EQ(r.status.code(), StatusCode::kAlreadyExists);
      EXPECT_TRUE(Contains(r.status.message(), "shadowed by " + *path)) << r.status.message();
    }
  EXPECT_TRUE(listed);
  EXPECT_TRUE(shadowed);
}

// ---------------------------------------------------------------------------
// Load errors, one category each
// ---------------------------------------------------------------------------

TEST(PluginHost, NotFoundListsTheDirectoriesSearched) {
  PluginHostOptions o = BuildTree();
  o.search_dirs.push_back("/nonexistent/plugins");
  PluginHost host(o);
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, "nope");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  const std::string& m = r.status().message();
  EXPECT_TRUE(Contains(m, "renderer plugin 'nope' not found")) << m;
  EXPECT_TRUE(Contains(m, "libnerfvins_renderer_nope.so")) << m;
  EXPECT_TRUE(Contains(m, Normal(testkit::PluginDir()))) << m;
  EXPECT_TRUE(Contains(m, "/nonexistent/plugins")) << m;

  // The same kind/name namespace: "mesh" is not a descriptor.
  r = host.Load(PluginKind::kDescriptor, "mesh");
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), "libnerfvins_descriptor_mesh.so"));

  r = host.Load(PluginKind::kRenderer, "/nonexistent/libnerfvins_renderer_x.so");
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(Contains(r.status().message(), "/nonexistent/libnerfvins_renderer_x.so"));

  r = host.Load(PluginKind::kRenderer, "Bad Name!");
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "invalid renderer plugin name 'Bad Name!'"));
}

TEST(PluginHost, DlopenFailureCarriesDlerror) {
  const std::string dir = testkit::MakeTempDir("notelf");
  const std::string path = dir + "/libnerfvins_renderer_notelf.so";
  std::ofstream(path) << "this is not an ELF file\n";
  PluginHost host(BuildTree());
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInternal);
  const std::string& m = r.status().message();
  EXPECT_TRUE(Contains(m, "dlopen failed")) << m;
  EXPECT_TRUE(Contains(m, path)) << m;
  // glibc says "invalid ELF header" or "file too short"; either way dlerror's text is there.
  EXPECT_TRUE(Contains(m, "ELF") || Contains(m, "too short")) << m;
}

TEST(PluginHost, MissingEntrySymbolIsUnimplemented) {
  PluginHost host(BuildTree());
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, "nosymbol");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnimplemented);
  EXPECT_TRUE(Contains(r.status().message(), "no entry point 'nerfvins_plugin_v1'"))
      << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), PluginPath("libnerfvins_renderer_nosymbol.so")));
}

TEST(PluginHost, AbiMismatchNamesBothVersions) {
  PluginHost host(BuildTree());
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, "abi99");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  const std::string& m = r.status().message();
  EXPECT_TRUE(Contains(m, "plugin ABI 99.0, host ABI 1.0")) << m;
  EXPECT_TRUE(Contains(m, PluginPath("libnerfvins_renderer_abi99.so"))) << m;

  // A library that only has a future entry point.
  r = host.Load(PluginKind::kRenderer, "futureabi");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Contains(r.status().message(), "nerfvins_plugin_v2 (plugin ABI 2.x), host ABI 1.0"))
      << r.status().message();
}

TEST(PluginHost, WrongKindAndWrongNameAreInvalidArgument) {
  PluginHost host(BuildTree());
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, "wrongkind");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(
      Contains(r.status().message(), "is a descriptor plugin ('wrongkind'), not a renderer"))
      << r.status().message();

  r = host.Load(PluginKind::kRenderer, "wrongname");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "reports the renderer name 'other'"))
      << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "expected libnerfvins_renderer_other.so"));
}

TEST(PluginHost, MissingVtableFunctionIsUnimplemented) {
  PluginHost host(BuildTree());
  Result<std::shared_ptr<const PluginLibrary>> r = host.Load(PluginKind::kRenderer, "missingfn");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kUnimplemented);
  EXPECT_TRUE(Contains(r.status().message(), "renderer plugin 'missingfn'"))
      << r.status().message();
  EXPECT_TRUE(Contains(r.status().message(), "required vtable function 'render' is NULL"));
}

TEST(PluginHost, CreateFailureCarriesThePluginsCodeAndMessage) {
  PluginHost host(BuildTree());
  Result<std::unique_ptr<PluginRenderer>> r = host.CreateRenderer("failcreate", "");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kResourceExhausted);
  const std::string& m = r.status().message();
  EXPECT_TRUE(Contains(m, "renderer plugin 'failcreate'")) << m;
  EXPECT_TRUE(Contains(m, "create failed: failcreate: simulated failure: cannot reserve 12 GiB"))
      << m;
}

TEST(PluginHost, InvalidOptions) {
  PluginHostOptions o;
  o.search_dirs = {"/a", ""};
  Status s = o.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(s.message(), "plugins.search_dirs[1] is empty")) << s.message();
  EXPECT_FALSE(PluginHost::Create(o).ok());
  // A host built from invalid options refuses every call with the same error.
  PluginHost host(o);
  EXPECT_EQ(host.Load(PluginKind::kRenderer, "mesh").status().message(), s.message());
  o = PluginHostOptions();
  o.required_abi_minor = NV_ABI_MINOR + 1;
  EXPECT_TRUE(Contains(o.Validate().message(), "plugins.required_abi_minor must be in [0, "));
}

TEST(PluginHost, OptionsFromYaml) {
  Result<PluginHostOptions> o = ParsePluginHostOptions(
      "search_dirs: [/x, /y]\nuse_env_path: false\nuse_default_dir: true\nrequired_abi_minor: 0\n");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->search_dirs, (std::vector<std::string>{"/x", "/y"}));
  EXPECT_FALSE(o->use_env_path);
  EXPECT_TRUE(o->use_default_dir);
  EXPECT_TRUE(ParsePluginHostOptions("").ok());

  struct Case {
    std::string yaml, expect;
  } cases[] = {
      {"serch_dirs: [/x]", "plugins.serch_dirs: unknown key"},
      {"search_dirs: /x", "plugins.search_dirs must be a list"},
      {"use_env_path: maybe", "plugins.use_env_path must be true or false, got 'maybe'"},
      {"required_abi_minor: 3", "plugins.required_abi_minor must be in [0, "},
      {"[1, 2]", "plugins must be a mapping"},
      {"{ a: [", "plugins: invalid YAML"},
  };
  for (const auto& c : cases) {
    Result<PluginHostOptions> r = ParsePluginHostOptions(c.yaml);
    ASSERT_FALSE(r.ok()) << c.yaml;
    EXPECT_TRUE(Contains(r.status().message(), c.expect)) << r.status().message();
  }
  // Key paths follow the caller's nesting.
  Result<PluginHostOptions> r = ParsePluginHostOptions("search_dirs: ['']", "server.plugins");
  ASSERT_FALSE(r.ok());
  EXPECT_TRUE(Contains(r.status().message(), "server.plugins.search_dirs[0] is empty"))
      << r.status().message();
}

// ---------------------------------------------------------------------------
// ListPlugins
// ---------------------------------------------------------------------------

TEST(PluginHost, ListPluginsReportsGoodAndBrokenPlugins) {
  const PluginListing listing = PluginHost(BuildTree()).ListPlugins();
  ASSERT_EQ(listing.searched_dirs.size(), 1u);
  auto find = [&](const std::string& name) -> const PluginInfo* {
    for (const auto& p : listing.plugins)
      if (p.name == name) return &p;
    return nullptr;
  };
  const PluginInfo* mesh = find("mesh");
  ASSERT_NE(mesh, nullptr);
  EXPECT_EQ(mesh->kind, PluginKind::kRenderer);
  EXPECT_EQ(mesh->version, "1.0.0");
  EXPECT_EQ(mesh->abi_major, 1u);
  EXPECT_EQ(mesh->abi_minor, 0u);
  EXPECT_TRUE(mesh->has_build_map);
  EXPECT_EQ(mesh->path, PluginPath("libnerfvins_renderer_mesh.so"));
  const PluginInfo* grid = find("testgrid");
  ASSERT_NE(grid, nullptr);
  EXPECT_EQ(grid->kind, PluginKind::kDescriptor);
  EXPECT_FALSE(grid->has_build_map);
  EXPECT_NE(find("stub"), nullptr);
  EXPECT_NE(find("failcreate"), nullptr);  // loads fine; only create fails

  std::map<std::string, StatusCode> rejected;
  for (const auto& r : listing.rejected)
    rejected[fs::path(r.path).filename().string()] = r.status.code();
  EXPECT_EQ(rejected["libnerfvins_renderer_abi99.so"], StatusCode::kFailedPrecondition);
  EXPECT_EQ(rejected["libnerfvins_renderer_futureabi.so"], StatusCode::kFailedPrecondition);
  EXPECT_EQ(rejected["libnerfvins_renderer_nosymbol.so"], StatusCode::kUnimplemented);
  EXPECT_EQ(rejected["libnerfvins_renderer_missingfn.so"], StatusCode::kUnimplemented);
  EXPECT_EQ(rejected["libnerfvins_renderer_wrongkind.so"], StatusCode::kInvalidArgument);
  EXPECT_EQ(rejected["libnerfvins_renderer_wrongname.so"], StatusCode::kInvalidArgument);
  EXPECT_EQ(find("abi99"), nullptr);
  EXPECT_EQ(find("other"), nullptr);
}

// ---------------------------------------------------------------------------
// Adapters, lifetime, BuildMap
// ---------------------------------------------------------------------------

TEST(PluginHost, RendererAdapterCopiesOutputsAndKeepsTheLibraryAlive) {
  std::unique_ptr<PluginRenderer> renderer;
  {
    PluginHost host(BuildTree());
    Result<std::unique_ptr<PluginRenderer>> r = host.CreateRenderer("stub");
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    renderer = std::move(r).value();
  }  // the host is gone; the instance holds the library
  const std::string path = PluginPath("libnerfvins_renderer_stub.so");
  void* probe = dlopen(path.c_str(), RTLD_NOW | RTLD_NOLOAD);
  EXPECT_NE(probe, nullptr) << "the library must stay loaded while an instance lives";
  if (probe) dlclose(probe);

  const SE3d T(ExpQuat(Vec3(0.1, 0.2, 0.3)), Vec3(1, 2, 3));
  Result<RenderedView> v = renderer->Render(T, SmallCamera());
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->rgb.cols, 64);
  EXPECT_EQ(v->rgb.rows, 48);
  EXPECT_EQ(v->rgb.type(), CV_8UC3);
  EXPECT_TRUE(v->depth.empty());  // the stub has no depth
  EXPECT_EQ(v->rgb.at<cv::Vec3b>(10, 10), cv::Vec3b(128, 128, 128));
  EXPECT_TRUE(v->T_map_rendered.isApprox(T, 1e-12));
  EXPECT_EQ(v->camera.width(), 64);
  EXPECT_NE(v->rgb.data, nullptr);
  // Plugin errors on an instance keep the plugin's code and name the plugin.
  Result<RenderedView> bad = renderer->Render(T, Camera());
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(bad.status().message(),
                       "renderer plugin 'stub' (" + path + "): render: camera.width"))
      << bad.status().message();
}

TEST(PluginHost, DescriptorAdapter) {
  PluginHost host(BuildTree());
  Result<std::unique_ptr<PluginDescriptorExtractor>> d =
      host.CreateDescriptor("testgrid", "step: 8");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ((*d)->name(), "testgrid");
  cv::Mat img(96, 128, CV_8UC1);
  cv::RNG rng(5);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  Result<FeatureSet> f = (*d)->DetectAndDescribe(img);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  ASSERT_GT(f->keypoints.size(), 50u);
  EXPECT_EQ(f->descriptors.rows, static_cast<int>(f->keypoints.size()));
  EXPECT_EQ(f->descriptors.cols, 32);
  EXPECT_EQ(f->descriptors.type(), CV_8U);
  EXPECT_EQ(f->norm_type, cv::NORM_HAMMING);
  // The same image as RGB gives the same keypoints (grey conversion).
  cv::Mat rgb;
  cv::Mat channels[] = {img, img, img};
  cv::merge(channels, 3, rgb);
  Result<FeatureSet> f_rgb = (*d)->DetectAndDescribe(rgb, cv::Mat(), 10);
  ASSERT_TRUE(f_rgb.ok());
  EXPECT_EQ(f_rgb->keypoints.size(), 10u);
  // A mask keeps keypoints in the allowed region.
  cv::Mat mask = cv::Mat::zeros(img.size(), CV_8UC1);
  mask(cv::Rect(0, 0, 64, 96)).setTo(255);
  Result<FeatureSet> fm = (*d)->DetectAndDescribe(img, mask);
  ASSERT_TRUE(fm.ok());
  ASSERT_FALSE(fm->keypoints.empty());
  for (const auto& k : fm->keypoints) EXPECT_LT(k.pt.x, 64.0f);
  // Host-side validation.
  EXPECT_EQ((*d)->DetectAndDescribe(cv::Mat(8, 8, CV_32FC1)).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ((*d)->DetectAndDescribe(img, cv::Mat(4, 4, CV_8UC1)).status().code(),
            StatusCode::kInvalidArgument);
  // Plugin-side errors name the plugin.
  Status s = (*d)->Configure("step: 0");
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(s.message(), "descriptor plugin 'testgrid'")) << s.message();
  EXPECT_TRUE(Contains(s.message(), "configure: testgrid config: step must be in [1, 1024]"));
  // A renderer is not a descriptor.
  EXPECT_EQ(host.CreateDescriptor("mesh").status().code(), StatusCode::kNotFound);
  EXPECT_EQ(host.CreateDescriptor(PluginPath("libnerfvins_renderer_mesh.so")).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(PluginHost, BuildMapForwardsProgressAndCancellation) {
  PluginHost host(BuildTree());
  const std::string map_dir = testkit::MakeTempDir("map");
  BuildMapRequest req;
  req.map_dir = map_dir;
  std::vector<std::pair<double, std::string>> calls;
  req.progress = [&](double f, const std::string& m) {
    calls.emplace_back(f, m);
    return true;
  };
  Result<std::string> metrics = host.BuildMap("stub", req);
  ASSERT_TRUE(metrics.ok()) << metrics.status().ToString();
  EXPECT_EQ(YAML::Load(*metrics)["stub_metric"].as<int>(), 7);
  ASSERT_EQ(calls.size(), 5u);
  EXPECT_DOUBLE_EQ(calls.back().first, 1.0);
  EXPECT_EQ(calls[2].second, "stub step 2/4");
  EXPECT_TRUE(fs::exists(map_dir + "/stub_model.txt"));

  req.progress = [](double f, const std::string&) { return f < 0.5; };
  Result<std::string> cancelled = host.BuildMap("stub", req);
  ASSERT_FALSE(cancelled.ok());
  EXPECT_EQ(cancelled.status().code(), StatusCode::kCancelled);
  EXPECT_TRUE(Contains(cancelled.status().message(), "stub step 2/4"))
      << cancelled.status().message();

  req.progress = [](double, const std::string&) -> bool { throw std::runtime_error("boom"); };
  Result<std::string> threw = host.BuildMap("stub", req);
  ASSERT_FALSE(threw.ok());
  EXPECT_EQ(threw.status().code(), StatusCode::kCancelled);
  EXPECT_TRUE(Contains(threw.status().message(), "the progress callback threw: boom"));

  req.progress = nullptr;
  Result<std::string> none = host.BuildMap("failcreate", req);
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kUnimplemented);
  EXPECT_TRUE(Contains(none.status().message(), "does not provide build_map"));

  req.map_dir = "";
  EXPECT_EQ(host.BuildMap("stub", req).status().code(), StatusCode::kInvalidArgument);
}

TEST(PluginHost, ConvenienceCreateRendererPlugin) {
  Result<std::unique_ptr<PluginRenderer>> r = CreateRendererPlugin("stub", "", BuildTree());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ((*r)->name(), "stub");
  PluginHostOptions bad;
  bad.search_dirs = {""};
  EXPECT_EQ(CreateRendererPlugin("stub", "", bad).status().code(), StatusCode::kInvalidArgument);
}

// ---------------------------------------------------------------------------
// The contract kit itself: passes on a correct plugin, catches a broken one.
// ---------------------------------------------------------------------------

TEST(PluginContractKit, DescriptorContractPassesOnTestgrid) {
  testkit::DescriptorContractOptions o;
  testkit::ExpectDescriptorContract(PluginPath("libnerfvins_descriptor_testgrid.so"), "testgrid",
                                    o);
}

TEST(PluginContractKit, CatchesARendererThatAcceptsInvalidConfig) {
  // The stub renderer ignores its config, which breaks the contract: the kit
  // must report it (and nothing may crash).
  ::testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    testkit::RendererContractOptions o;
    o.camera = ToNvCamera(SmallCamera());
    testkit::ExpectRendererContract(PluginPath("libnerfvins_renderer_stub.so"), "stub", o);
  }
  bool found = false;
  for (int i = 0; i < failures.size(); ++i)
    if (Contains(failures.GetTestPartResult(i).message(), "create must reject the config"))
      found = true;
  EXPECT_TRUE(found) << "the contract kit did not flag the stub's lax create()";
}

TEST(PluginContractKit, CatchesAWrongName) {
  ::testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    testkit::ExpectEntryPointContract(PluginPath("libnerfvins_renderer_wrongname.so"),
                                      NV_KIND_RENDERER, "wrongname");
  }
  EXPECT_GE(failures.size(), 1);
}

}  // namespace
}  // namespace nerfvins
