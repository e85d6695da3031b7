// Unit tests of the header-only plugin SDK helpers (nerfvins/plugin_helpers.hpp).
#include "nerfvins/plugin_helpers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>

namespace nerfvins::sdk {
namespace {

TEST(PluginHelpers, GuardConvertsEveryExceptionKind) {
  ErrorStore store;
  EXPECT_EQ(Guard(store, [] {}), NV_OK);
  EXPECT_STREQ(store.c_str(), "");
  EXPECT_EQ(Guard(store, [] { Fail(NV_ERR_NOT_FOUND, "map 'x' not found"); }), NV_ERR_NOT_FOUND);
  EXPECT_STREQ(store.c_str(), "map 'x' not found");
  EXPECT_EQ(Guard(store, [] { throw std::bad_alloc(); }), NV_ERR_RESOURCE_EXHAUSTED);
  EXPECT_STREQ(store.c_str(), "out of memory");
  EXPECT_EQ(Guard(store, [] { throw std::invalid_argument("bad x"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "bad x");
  EXPECT_EQ(Guard(store, [] { throw std::out_of_range("idx 9"); }), NV_ERR_OUT_OF_RANGE);
  EXPECT_EQ(Guard(store, [] { throw std::runtime_error("boom"); }), NV_ERR_INTERNAL);
  EXPECT_STREQ(store.c_str(), "internal error: boom");
  EXPECT_EQ(Guard(store, [] { throw 42; }), NV_ERR_INTERNAL);
  EXPECT_STREQ(store.c_str(), "internal error: unknown exception");
  // A status returned without a message stores the code's name.
  EXPECT_EQ(Guard(store, [] { return NV_ERR_DATA_LOSS; }), NV_ERR_DATA_LOSS);
  EXPECT_STREQ(store.c_str(), "DATA_LOSS");
  // Success clears the previous message.
  EXPECT_EQ(Guard(store, [] { return NV_OK; }), NV_OK);
  EXPECT_STREQ(store.c_str(), "");
  // Error(NV_OK, ...) would be a bug; it becomes INTERNAL.
  EXPECT_EQ(Guard(store, [] { throw Error(NV_OK, "oops"); }), NV_ERR_INTERNAL);
}

struct Thing : InstanceBase {
  int value = 0;
};

TEST(PluginHelpers, CreateCallDestroyLastError) {
  EXPECT_NE(LastError(nullptr), nullptr);
  void* h = reinterpret_cast<void*>(0x1);
  EXPECT_EQ(
      Create<Thing>(
          &h, []() -> std::unique_ptr<Thing> { Fail(NV_ERR_INVALID_ARGUMENT, "bad config"); }),
      NV_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(h, nullptr);
  EXPECT_STREQ(LastError(nullptr), "bad config");
  EXPECT_EQ(Create<Thing>(nullptr, [] { return std::make_unique<Thing>(); }),
            NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(LastError(nullptr), "out_handle is NULL");

  ASSERT_EQ(Create<Thing>(&h,
                          [] {
                            auto t = std::make_unique<Thing>();
                            t->value = 5;
                            return t;
                          }),
            NV_OK);
  ASSERT_NE(h, nullptr);
  EXPECT_STREQ(LastError(h), "");
  EXPECT_EQ(Call<Thing>(h, [](Thing& t) { EXPECT_EQ(t.value, 5); }), NV_OK);
  EXPECT_EQ(Call<Thing>(h, [](Thing&) { Fail(NV_ERR_FAILED_PRECONDITION, "no map"); }),
            NV_ERR_FAILED_PRECONDITION);
  EXPECT_STREQ(LastError(h), "no map");
  EXPECT_EQ(Call<Thing>(nullptr, [](Thing&) {}), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(LastError(nullptr), "handle is NULL");
  Destroy(h);
  Destroy(nullptr);  // no-op
}

/// "value: N" sets value; anything else is an error that changes nothing.
void ApplyThingConfig(Thing& t, const char* yaml) {
  CheckNotNull(yaml, "config_yaml");
  const std::string text(yaml);
  if (text.empty()) return;
  if (text.rfind("value: ", 0) != 0) Fail(NV_ERR_INVALID_ARGUMENT, "unknown key in '" + text + "'");
  t.value = std::stoi(text.substr(7));
}

TEST(PluginHelpers, CreateConfiguredAndReconfigure) {
  constexpr auto create = CreateConfigured<Thing, ApplyThingConfig>;
  constexpr auto configure = Reconfigure<Thing, ApplyThingConfig>;
  void* h = reinterpret_cast<void*>(0x1);
  EXPECT_EQ(create("colour: red", &h), NV_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(h, nullptr);
  EXPECT_STREQ(LastError(nullptr), "unknown key in 'colour: red'");
  EXPECT_EQ(create(nullptr, &h), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(LastError(nullptr), "config_yaml is NULL");
  ASSERT_EQ(create("value: 3", &h), NV_OK);
  EXPECT_EQ(static_cast<Thing*>(static_cast<InstanceBase*>(h))->value, 3);
  EXPECT_EQ(configure(h, "value: 8"), NV_OK);
  EXPECT_EQ(static_cast<Thing*>(static_cast<InstanceBase*>(h))->value, 8);
  EXPECT_EQ(configure(h, "nope"), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(LastError(h), "unknown key in 'nope'");
  EXPECT_EQ(static_cast<Thing*>(static_cast<InstanceBase*>(h))->value, 8);
  EXPECT_EQ(configure(nullptr, "value: 1"), NV_ERR_INVALID_ARGUMENT);
  Destroy(h);
}

TEST(PluginHelpers, ThreadErrorsAreThreadLocal) {
  ThreadErrors().Set(NV_ERR_INTERNAL, "main thread");
  std::string other;
  std::thread t([&] { other = LastError(nullptr); });
  t.join();
  EXPECT_EQ(other, "");
  EXPECT_STREQ(LastError(nullptr), "main thread");
}

nv_plugin_v1 Info() {
  static const nv_renderer_vtable_v1 vt{};
  nv_plugin_v1 info{};
  info.struct_size = sizeof(info);
  info.abi_major = NV_ABI_MAJOR;
  info.abi_minor = NV_ABI_MINOR;
  info.kind = NV_KIND_RENDERER;
  info.name = "x";
  info.version = "1";
  info.description = "d";
  info.renderer = &vt;
  return info;
}

TEST(PluginHelpers, FillPluginInfoRespectsStructSize) {
  EXPECT_NE(FillPluginInfo(nullptr, Info()), 0);
  nv_plugin_v1 tiny{};
  tiny.struct_size = 4;
  EXPECT_NE(FillPluginInfo(&tiny, Info()), 0);

  nv_plugin_v1 full{};
  full.struct_size = sizeof(full);
  ASSERT_EQ(FillPluginInfo(&full, Info()), 0);
  EXPECT_EQ(full.struct_size, sizeof(full));
  EXPECT_STREQ(full.name, "x");
  EXPECT_NE(full.renderer, nullptr);

  struct {
    nv_plugin_v1 s;
    unsigned char canary[16];
  } buf;
  std::memset(&buf, 0xCD, sizeof(buf));
  buf.s.struct_size = static_cast<uint32_t>(offsetof(nv_plugin_v1, kind) + sizeof(int32_t));
  ASSERT_EQ(FillPluginInfo(&buf.s, Info()), 0);
  EXPECT_EQ(buf.s.abi_major, static_cast<uint32_t>(NV_ABI_MAJOR));
  EXPECT_EQ(buf.s.kind, NV_KIND_RENDERER);
  const unsigned char* b = reinterpret_cast<const unsigned char*>(&buf);
  for (size_t i = buf.s.struct_size; i < sizeof(buf); ++i) ASSERT_EQ(b[i], 0xCD) << "byte " << i;
}

TEST(PluginHelpers, CheckCameraNamesTheField) {
  nv_camera c{};
  c.width = 640, c.height = 480, c.fx = 500, c.fy = 500, c.cx = 320, c.cy = 240;
  ErrorStore store;
  EXPECT_EQ(Guard(store, [&] { CheckCamera(&c); }), NV_OK);
  auto fails_with = [&](nv_camera bad, const std::string& msg) {
    EXPECT_EQ(Guard(store, [&] { CheckCamera(&bad, "cam"); }), NV_ERR_INVALID_ARGUMENT);
    EXPECT_NE(std::string(store.c_str()).find(msg), std::string::npos) << store.c_str();
  };
  nv_camera b = c;
  b.width = 0;
  fails_with(b, "cam.width must be in [1, 16384], got 0");
  b = c;
  b.fx = -1;
  fails_with(b, "cam.fx must be finite and > 0");
  b = c;
  b.cy = std::numeric_limits<double>::quiet_NaN();
  fails_with(b, "cam.cy must be finite");
  b = c;
  b.distortion_model = 3;
  fails_with(b, "cam.distortion_model must be 0 (none), 1 (radtan) or 2 (equidistant)");
  b = c;
  b.distortion[2] = std::numeric_limits<double>::infinity();
  fails_with(b, "cam.distortion[2] must be finite");
  EXPECT_EQ(Guard(store, [&] { CheckCamera(nullptr, "cam"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "cam is NULL");
}

TEST(PluginHelpers, CheckPoseAndToMatrix) {
  const double s = std::sqrt(0.5);
  nv_pose p{0, 0, s * 1.0004, s * 1.0004, 1, 2, 3};  // slightly off unit: normalized
  nv_pose q{};
  ErrorStore store;
  ASSERT_EQ(Guard(store, [&] { q = CheckPose(&p); }), NV_OK);
  EXPECT_NEAR(q.qz * q.qz + q.qw * q.qw, 1.0, 1e-12);
  const PoseMatrix m = ToMatrix(q);  // 90 deg about z
  EXPECT_NEAR(m.R[0], 0.0, 1e-12);
  EXPECT_NEAR(m.R[1], -1.0, 1e-12);
  EXPECT_NEAR(m.R[3], 1.0, 1e-12);
  EXPECT_NEAR(m.R[8], 1.0, 1e-12);
  EXPECT_EQ(m.t[2], 3.0);
  nv_pose bad = p;
  bad.qw = 2;
  EXPECT_EQ(Guard(store, [&] { CheckPose(&bad, "T"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::string(store.c_str()).find("T quaternion is not unit length"), std::string::npos);
  bad = p;
  bad.ty = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(Guard(store, [&] { CheckPose(&bad, "T"); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "T has a non-finite value");
}

TEST(PluginHelpers, CheckImage) {
  uint8_t data[12] = {};
  nv_image img{2, 2, 6, NV_PIXEL_RGB8, data};
  ErrorStore store;
  EXPECT_EQ(Guard(store, [&] { CheckImage(&img); }), NV_OK);
  img.stride = 5;
  EXPECT_EQ(Guard(store, [&] { CheckImage(&img); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "image.stride 5 is smaller than width * 3");
  img.stride = 6;
  EXPECT_EQ(Guard(store, [&] { CheckImage(&img, "mask", 1u << NV_PIXEL_GRAY8); }),
            NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "mask.format 2 is not an accepted pixel format");
  img.data = nullptr;
  EXPECT_EQ(Guard(store, [&] { CheckImage(&img); }), NV_ERR_INVALID_ARGUMENT);
  EXPECT_STREQ(store.c_str(), "image.data is NULL");
}

TEST(PluginHelpers, ProgressReportsAndCancels) {
  struct Log {
    double last = -1;
    int calls = 0;
    double stop_at = 0.5;
  } log;
  auto fn = [](void* user, double f, const char*) -> int {
    auto* l = static_cast<Log*>(user);
    l->last = f;
    ++l->calls;
    return f >= l->stop_at ? 1 : 0;
  };
  const Progress p(fn, &log);
  EXPECT_TRUE(p.Report(-0.5, "clamped"));
  EXPECT_EQ(log.last, 0.0);
  EXPECT_FALSE(p.Report(0.7, "stop"));
  ErrorStore store;
  EXPECT_EQ(Guard(store, [&] { p.ReportOrThrow(0.9, "step 9"); }), NV_ERR_CANCELLED);
  EXPECT_STREQ(store.c_str(), "cancelled by the host at: step 9");
  const Progress none(nullptr, nullptr);
  EXPECT_TRUE(none.Report(0.5, "ignored"));
  EXPECT_STREQ(StatusName(NV_ERR_CANCELLED), "CANCELLED");
  EXPECT_STREQ(StatusName(77), "UNKNOWN");
  EXPECT_STREQ(KindName(NV_KIND_DESCRIPTOR), "descriptor");
}

}  // namespace
}  // namespace nerfvins::sdk
