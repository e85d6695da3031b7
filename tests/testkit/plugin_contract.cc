#include "tests/testkit/plugin_contract.h"

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <memory>

namespace nerfvins::testkit {

namespace {

/// dlopen'd library, closed on scope exit.
struct Library {
  void* handle = nullptr;
  nv_plugin_entry_v1_fn entry = nullptr;
  ~Library() {
    if (handle) dlclose(handle);
  }
};

bool Open(const std::string& path, Library* lib) {
  lib->handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (lib->handle == nullptr) {
    const char* e = dlerror();
    ADD_FAILURE() << "contract: dlopen(" << path << ") failed: " << (e ? e : "?");
    return false;
  }
  void* sym = dlsym(lib->handle, NV_PLUGIN_ENTRY_V1);
  if (sym == nullptr) {
    ADD_FAILURE() << "contract: " << path << " does not export " << NV_PLUGIN_ENTRY_V1;
    return false;
  }
  std::memcpy(&lib->entry, &sym, sizeof(sym));
  return true;
}

bool Fill(const Library& lib, nv_plugin_v1* info) {
  std::memset(info, 0, sizeof(*info));
  info->struct_size = sizeof(nv_plugin_v1);
  const int rc = lib.entry(info);
  EXPECT_EQ(rc, 0) << "contract: the entry point must return 0 for a valid struct";
  return rc == 0;
}

/// A message pointer must never be NULL, and non-empty after a failure.
void ExpectMessage(const char* msg, bool after_failure, const std::string& context) {
  EXPECT_NE(msg, nullptr) << "contract: last_error returned NULL (" << context << ")";
  if (msg != nullptr && after_failure) {
    EXPECT_GT(std::strlen(msg), 0u)
        << "contract: a failure left an empty message (" << context << ")";
  }
}

std::vector<nv_camera> InvalidCameras(const nv_camera& valid) {
  std::vector<nv_camera> bad;
  nv_camera c = valid;
  c.width = 0;
  bad.push_back(c);
  c = valid;
  c.height = -5;
  bad.push_back(c);
  c = valid;
  c.fx = 0.0;
  bad.push_back(c);
  c = valid;
  c.fy = -100.0;
  bad.push_back(c);
  c = valid;
  c.cx = std::numeric_limits<double>::quiet_NaN();
  bad.push_back(c);
  c = valid;
  c.distortion_model = 7;
  bad.push_back(c);
  c = valid;
  c.distortion_model = NV_DISTORTION_RADTAN;
  c.distortion[1] = std::numeric_limits<double>::infinity();
  bad.push_back(c);
  c = valid;
  c.width = 1 << 30;
  bad.push_back(c);
  return bad;
}

std::string CameraLabel(const nv_camera& c) {
  return "camera " + std::to_string(c.width) + "x" + std::to_string(c.height) + " fx " +
         std::to_string(c.fx) + " fy " + std::to_string(c.fy) + " cx " + std::to_string(c.cx) +
         " model " + std::to_string(c.distortion_model) + " d1 " + std::to_string(c.distortion[1]);
}

/// Deterministic textured image (random 8x8 blocks + a smooth gradient).
std::vector<uint8_t> TexturedImage(int w, int h, int channels) {
  std::vector<uint8_t> img(static_cast<size_t>(w) * h * channels);
  uint32_t s = 2024u;
  std::vector<uint8_t> blocks(static_cast<size_t>((w / 8 + 1) * (h / 8 + 1)));
  for (auto& b : blocks) {
    s = s * 1664525u + 1013904223u;
    b = static_cast<uint8_t>(s >> 24);
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int v = (blocks[(y / 8) * (w / 8 + 1) + x / 8] * 3 + (x + y) % 64) / 4;
      for (int c = 0; c < channels; ++c)
        img[(static_cast<size_t>(y) * w + x) * channels + c] = static_cast<uint8_t>(v + 10 * c);
    }
  return img;
}

/// The create / configure rules both vtables share: create rejects each
/// invalid config (leaving *out_handle NULL, with a message in
/// last_error(NULL)) and a NULL out_handle; configure(NULL handle) fails.
template <typename Vtable>
void ExpectCreateRejectsBadInput(const Vtable& vt, const std::vector<std::string>& invalid_yamls,
                                 const std::string& valid_yaml) {
  for (const auto& yaml : invalid_yamls) {
    void* h = reinterpret_cast<void*>(0x1);  // must be reset to NULL
    const nv_status rc = vt.create(yaml.c_str(), &h);
    EXPECT_NE(rc, NV_OK) << "contract: create must reject the config:\n" << yaml;
    if (rc == NV_OK) {
      vt.destroy(h);
      continue;
    }
    EXPECT_EQ(h, nullptr) << "contract: a failed create must leave *out_handle NULL";
    ExpectMessage(vt.last_error(nullptr), true, "create with invalid config: " + yaml);
  }
  EXPECT_NE(vt.create(valid_yaml.c_str(), nullptr), NV_OK)
      << "contract: create(config, NULL) must fail";
  ExpectMessage(vt.last_error(nullptr), true, "create with out_handle NULL");
  EXPECT_NE(vt.configure(nullptr, ""), NV_OK) << "contract: configure(NULL) must fail";
}

/// configure of a live instance rejects each invalid config with a message.
template <typename Vtable>
void ExpectConfigureRejects(const Vtable& vt, void* h,
                            const std::vector<std::string>& invalid_yamls) {
  for (const auto& yaml : invalid_yamls) {
    EXPECT_NE(vt.configure(h, yaml.c_str()), NV_OK) << "contract: configure must reject:\n" << yaml;
    ExpectMessage(vt.last_error(h), true, "configure with invalid config: " + yaml);
  }
}

}  // namespace

std::vector<std::string> DefaultInvalidConfigs() {
  return {"{ this is: [not, valid yaml", "- a\n- list\n", "no_such_option_xyz: 1\n"};
}

void ExpectEntryPointContract(const std::string& so_path, nv_plugin_kind kind,
                              const std::string& name) {
  SCOPED_TRACE("entry point contract of " + so_path);
  Library lib;
  if (!Open(so_path, &lib)) return;

  EXPECT_NE(lib.entry(nullptr), 0) << "contract: entry(NULL) must return non-zero";

  nv_plugin_v1 info;
  if (!Fill(lib, &info)) return;
  EXPECT_EQ(info.struct_size, sizeof(nv_plugin_v1)) << "contract: struct_size belongs to the host";
  EXPECT_EQ(info.abi_major, static_cast<uint32_t>(NV_ABI_MAJOR));
  EXPECT_EQ(info.kind, kind) << "contract: wrong kind";
  ASSERT_NE(info.name, nullptr) << "contract: name is NULL";
  EXPECT_EQ(std::string(info.name), name);
  EXPECT_NE(info.version, nullptr) << "contract: version is NULL";
  EXPECT_NE(info.description, nullptr) << "contract: description is NULL";
  if (kind == NV_KIND_RENDERER) {
    EXPECT_EQ(info.descriptor, nullptr) << "contract: a renderer leaves the descriptor vtable NULL";
    ASSERT_NE(info.renderer, nullptr) << "contract: the renderer vtable is NULL";
    EXPECT_NE(info.renderer->create, nullptr);
    EXPECT_NE(info.renderer->destroy, nullptr);
    EXPECT_NE(info.renderer->configure, nullptr);
    EXPECT_NE(info.renderer->load_map, nullptr);
    EXPECT_NE(info.renderer->render, nullptr);
    EXPECT_NE(info.renderer->last_error, nullptr);
  } else {
    EXPECT_EQ(info.renderer, nullptr) << "contract: a descriptor leaves the renderer vtable NULL";
    ASSERT_NE(info.descriptor, nullptr) << "contract: the descriptor vtable is NULL";
    EXPECT_NE(info.descriptor->create, nullptr);
    EXPECT_NE(info.descriptor->destroy, nullptr);
    EXPECT_NE(info.descriptor->configure, nullptr);
    EXPECT_NE(info.descriptor->detect_describe, nullptr);
    EXPECT_NE(info.descriptor->last_error, nullptr);
  }

  // A host that knows a shorter struct: the plugin must not write past it.
  struct {
    nv_plugin_v1 s;
    unsigned char canary[64];
  } buf;
  std::memset(&buf, 0xA5, sizeof(buf));
  const size_t truncated = offsetof(nv_plugin_v1, name);
  buf.s.struct_size = static_cast<uint32_t>(truncated);
  const int rc = lib.entry(&buf.s);
  EXPECT_EQ(buf.s.struct_size, truncated) << "contract: the plugin changed struct_size";
  if (rc == 0) {
    EXPECT_EQ(buf.s.abi_major, static_cast<uint32_t>(NV_ABI_MAJOR));
  }
  const unsigned char* bytes = reinterpret_cast<const unsigned char*>(&buf);
  size_t written_past = 0;
  for (size_t i = truncated; i < sizeof(buf); ++i)
    if (bytes[i] != 0xA5) ++written_past;
  EXPECT_EQ(written_past, 0u) << "contract: the entry point wrote past struct_size = " << truncated;
}

void ExpectRendererContract(const std::string& so_path, const std::string& name,
                            const RendererContractOptions& o) {
  ExpectEntryPointContract(so_path, NV_KIND_RENDERER, name);
  SCOPED_TRACE("renderer contract of " + so_path);
  Library lib;
  if (!Open(so_path, &lib)) return;
  nv_plugin_v1 info;
  if (!Fill(lib, &info) || info.renderer == nullptr) return;
  const nv_renderer_vtable_v1& vt = *info.renderer;
  if (!vt.create || !vt.destroy || !vt.configure || !vt.load_map || !vt.render || !vt.last_error)
    return;  // reported by ExpectEntryPointContract

  ExpectMessage(vt.last_error(nullptr), false, "last_error(NULL) before any call");

  // create: invalid configs and arguments; a NULL handle.
  ExpectCreateRejectsBadInput(vt, o.invalid_config_yamls, o.valid_config_yaml);
  EXPECT_NE(vt.load_map(nullptr, "/tmp"), NV_OK) << "contract: load_map(NULL) must fail";
  {
    nv_render_result r{};
    EXPECT_NE(vt.render(nullptr, &o.pose, &o.camera, &r), NV_OK)
        << "contract: render(NULL) must fail";
  }
  ExpectMessage(vt.last_error(nullptr), false, "after calls with a NULL handle");
  vt.destroy(nullptr);

  void* h = nullptr;
  const nv_status rc = vt.create(o.valid_config_yaml.c_str(), &h);
  ASSERT_EQ(rc, NV_OK) << "contract: create with the valid config failed: "
                       << (vt.last_error(nullptr) ? vt.last_error(nullptr) : "(NULL)");
  ASSERT_NE(h, nullptr) << "contract: create returned OK but no handle";
  ExpectMessage(vt.last_error(h), false, "last_error(handle) after create");

  // configure.
  ExpectConfigureRejects(vt, h, o.invalid_config_yamls);
  EXPECT_NE(vt.configure(h, nullptr), NV_OK) << "contract: configure(h, NULL) must fail";

  // load_map.
  EXPECT_NE(vt.load_map(h, "/nonexistent/nerfvins/contract/map"), NV_OK)
      << "contract: load_map of a missing folder must fail";
  ExpectMessage(vt.last_error(h), true, "load_map of a missing folder");
  EXPECT_NE(vt.load_map(h, nullptr), NV_OK) << "contract: load_map(h, NULL) must fail";
  if (!o.map_dir.empty()) {
    EXPECT_EQ(vt.load_map(h, o.map_dir.c_str()), NV_OK)
        << "contract: load_map(" << o.map_dir << ") failed: " << vt.last_error(h);
  }

  // render with invalid inputs.
  nv_render_result out{};
  for (const nv_camera& bad : InvalidCameras(o.camera)) {
    EXPECT_NE(vt.render(h, &o.pose, &bad, &out), NV_OK)
        << "contract: render must reject " << CameraLabel(bad);
    ExpectMessage(vt.last_error(h), true, "render with " + CameraLabel(bad));
  }
  {
    nv_pose bad_pose = o.pose;
    bad_pose.tx = std::numeric_limits<double>::quiet_NaN();
    EXPECT_NE(vt.render(h, &bad_pose, &o.camera, &out), NV_OK) << "contract: NaN pose accepted";
    ExpectMessage(vt.last_error(h), true, "render with a NaN pose");
    bad_pose = o.pose;
    bad_pose.qx = bad_pose.qy = bad_pose.qz = bad_pose.qw = 0.0;
    EXPECT_NE(vt.render(h, &bad_pose, &o.camera, &out), NV_OK)
        << "contract: zero quaternion accepted";
    EXPECT_NE(vt.render(h, nullptr, &o.camera, &out), NV_OK) << "contract: NULL pose accepted";
    EXPECT_NE(vt.render(h, &o.pose, nullptr, &out), NV_OK) << "contract: NULL camera accepted";
    EXPECT_NE(vt.render(h, &o.pose, &o.camera, nullptr), NV_OK) << "contract: NULL out accepted";
    ExpectMessage(vt.last_error(h), true, "render with NULL out");
  }

  // A valid render, then one at another size.
  auto check_render = [&](const nv_camera& cam, const std::string& label) {
    SCOPED_TRACE(label);
    nv_render_result r;
    std::memset(&r, 0, sizeof(r));
    const nv_status st = vt.render(h, &o.pose, &cam, &r);
    ASSERT_EQ(st, NV_OK) << "contract: render failed: " << vt.last_error(h);
    ExpectMessage(vt.last_error(h), false, "after a successful render");
    if (o.output_matches_camera) {
      EXPECT_EQ(r.width, cam.width);
      EXPECT_EQ(r.height, cam.height);
    }
    ASSERT_GT(r.width, 0);
    ASSERT_GT(r.height, 0);
    EXPECT_EQ(r.camera.width, r.width) << "contract: the returned camera must match the image";
    EXPECT_EQ(r.camera.height, r.height);
    ASSERT_NE(r.rgb, nullptr) << "contract: rgb is NULL";
    // Touch every byte (a short buffer shows up under ASan / as a crash here).
    uint64_t sum = 0;
    const size_t n = static_cast<size_t>(r.width) * r.height * 3;
    for (size_t i = 0; i < n; ++i) sum += r.rgb[i];
    volatile uint64_t sink = sum;
    (void)sink;
    if (o.expects_depth) {
      EXPECT_NE(r.depth, nullptr) << "contract: depth expected";
    }
    if (r.depth != nullptr) {
      size_t bad = 0;
      for (size_t i = 0; i < static_cast<size_t>(r.width) * r.height; ++i) {
        const float d = r.depth[i];
        if (!(std::isnan(d) || (std::isfinite(d) && d >= 0.0f))) ++bad;
      }
      EXPECT_EQ(bad, 0u) << "contract: depth must be finite >= 0 or NaN";
    }
    const nv_pose& p = r.T_map_rendered;
    const double qn = std::sqrt(p.qx * p.qx + p.qy * p.qy + p.qz * p.qz + p.qw * p.qw);
    EXPECT_NEAR(qn, 1.0, 1e-6) << "contract: T_map_rendered must have a unit quaternion";
    EXPECT_TRUE(std::isfinite(p.tx) && std::isfinite(p.ty) && std::isfinite(p.tz));
  };
  check_render(o.camera, "render with the valid camera");
  nv_camera half = o.camera;
  half.width = std::max(1, o.camera.width / 2);
  half.height = std::max(1, o.camera.height / 2);
  half.fx *= 0.5;
  half.fy *= 0.5;
  half.cx = (o.camera.cx + 0.5) * 0.5 - 0.5;
  half.cy = (o.camera.cy + 0.5) * 0.5 - 0.5;
  check_render(half, "render at half size");
  check_render(o.camera, "render at full size again");

  // A second instance alive at the same time; destroy in creation order.
  void* h2 = nullptr;
  EXPECT_EQ(vt.create(o.valid_config_yaml.c_str(), &h2), NV_OK);
  if (h2 != nullptr) {
    if (!o.map_dir.empty()) {
      EXPECT_EQ(vt.load_map(h2, o.map_dir.c_str()), NV_OK);
    }
    nv_render_result r2{};
    EXPECT_EQ(vt.render(h2, &o.pose, &half, &r2), NV_OK) << vt.last_error(h2);
  }
  vt.destroy(h);
  vt.destroy(h2);

  if (vt.build_map != nullptr) {
    const char* metrics = nullptr;
    EXPECT_NE(vt.build_map(nullptr, &metrics), NV_OK) << "contract: build_map(NULL) must fail";
    ExpectMessage(vt.last_error(nullptr), true, "build_map(NULL)");
    nv_build_request req{};
    req.map_dir = nullptr;
    req.config_yaml = "";
    EXPECT_NE(vt.build_map(&req, &metrics), NV_OK) << "contract: build_map without map_dir";
    ExpectMessage(vt.last_error(nullptr), true, "build_map without map_dir");
  }
}

void ExpectDescriptorContract(const std::string& so_path, const std::string& name,
                              const DescriptorContractOptions& o) {
  ExpectEntryPointContract(so_path, NV_KIND_DESCRIPTOR, name);
  SCOPED_TRACE("descriptor contract of " + so_path);
  Library lib;
  if (!Open(so_path, &lib)) return;
  nv_plugin_v1 info;
  if (!Fill(lib, &info) || info.descriptor == nullptr) return;
  const nv_descriptor_vtable_v1& vt = *info.descriptor;
  if (!vt.create || !vt.destroy || !vt.configure || !vt.detect_describe || !vt.last_error) return;

  ExpectMessage(vt.last_error(nullptr), false, "last_error(NULL) before any call");
  ExpectCreateRejectsBadInput(vt, o.invalid_config_yamls, o.valid_config_yaml);
  const std::vector<uint8_t> gray = TexturedImage(o.width, o.height, 1);
  const std::vector<uint8_t> rgb = TexturedImage(o.width, o.height, 3);
  const nv_image gray_img{o.width, o.height, o.width, NV_PIXEL_GRAY8, gray.data()};
  const nv_image rgb_img{o.width, o.height, 3 * o.width, NV_PIXEL_RGB8, rgb.data()};
  nv_features f{};
  EXPECT_NE(vt.detect_describe(nullptr, &gray_img, nullptr, 0, &f), NV_OK)
      << "contract: detect_describe(NULL handle) must fail";
  vt.destroy(nullptr);

  void* h = nullptr;
  ASSERT_EQ(vt.create(o.valid_config_yaml.c_str(), &h), NV_OK)
      << "contract: create with the valid config failed: " << vt.last_error(nullptr);
  ASSERT_NE(h, nullptr);
  ExpectMessage(vt.last_error(h), false, "last_error(handle) after create");
  ExpectConfigureRejects(vt, h, o.invalid_config_yamls);

  // Invalid images and masks.
  std::vector<std::pair<std::string, nv_image>> bad_images;
  nv_image b = gray_img;
  b.data = nullptr;
  bad_images.push_back({"data NULL", b});
  b = gray_img;
  b.width = 0;
  bad_images.push_back({"width 0", b});
  b = gray_img;
  b.height = -1;
  bad_images.push_back({"height -1", b});
  b = gray_img;
  b.format = 9;
  bad_images.push_back({"format 9", b});
  b = rgb_img;
  b.stride = o.width;  // < 3 * width
  bad_images.push_back({"stride too small", b});
  for (const auto& [label, img] : bad_images) {
    EXPECT_NE(vt.detect_describe(h, &img, nullptr, 0, &f), NV_OK)
        << "contract: detect_describe must reject an image with " << label;
    ExpectMessage(vt.last_error(h), true, "detect_describe with " + label);
  }
  EXPECT_NE(vt.detect_describe(h, nullptr, nullptr, 0, &f), NV_OK) << "contract: NULL image";
  EXPECT_NE(vt.detect_describe(h, &gray_img, nullptr, 0, nullptr), NV_OK) << "contract: NULL out";
  const std::vector<uint8_t> small_mask(static_cast<size_t>(o.width / 2) * o.height, 255);
  const nv_image small{o.width / 2, o.height, o.width / 2, NV_PIXEL_GRAY8, small_mask.data()};
  EXPECT_NE(vt.detect_describe(h, &gray_img, &small, 0, &f), NV_OK)
      << "contract: a mask of another size must be rejected";

  auto check = [&](const nv_image& img, const nv_image* mask, int max_features,
                   const std::string& label) {
    SCOPED_TRACE(label);
    nv_features out;
    std::memset(&out, 0, sizeof(out));
    ASSERT_EQ(vt.detect_describe(h, &img, mask, max_features, &out), NV_OK) << vt.last_error(h);
    ExpectMessage(vt.last_error(h), false, "after a successful detect_describe");
    EXPECT_GT(out.count, 0) << "contract: a textured image must give features";
    if (max_features > 0) {
      EXPECT_LE(out.count, max_features) << "contract: max_features ignored";
    }
    EXPECT_GT(out.descriptor_size, 0);
    EXPECT_TRUE(out.descriptor_type == NV_DESC_U8 || out.descriptor_type == NV_DESC_F32);
    EXPECT_TRUE(out.norm_type == NV_NORM_HAMMING || out.norm_type == NV_NORM_L2);
    if (out.norm_type == NV_NORM_HAMMING) {
      EXPECT_EQ(out.descriptor_type, NV_DESC_U8);
    }
    if (out.count <= 0) return;
    ASSERT_NE(out.keypoints, nullptr);
    ASSERT_NE(out.descriptors, nullptr);
    size_t outside = 0, masked = 0;
    for (int i = 0; i < out.count; ++i) {
      const nv_keypoint& k = out.keypoints[i];
      if (!(k.x >= -0.5f && k.y >= -0.5f && k.x < o.width - 0.5f && k.y < o.height - 0.5f))
        ++outside;
      if (mask != nullptr && k.x >= o.width / 2 + 1.0f) ++masked;
    }
    EXPECT_EQ(outside, 0u) << "contract: keypoints outside the image";
    EXPECT_EQ(masked, 0u) << "contract: keypoints where the mask forbids them";
    const size_t elem = out.descriptor_type == NV_DESC_U8 ? 1 : 4;
    const auto* d = static_cast<const unsigned char*>(out.descriptors);
    uint64_t sum = 0;
    for (size_t i = 0; i < static_cast<size_t>(out.count) * out.descriptor_size * elem; ++i)
      sum += d[i];
    volatile uint64_t sink = sum;
    (void)sink;
  };
  check(gray_img, nullptr, 0, "gray image");
  check(rgb_img, nullptr, 0, "RGB image");
  check(gray_img, nullptr, 10, "max_features 10");
  std::vector<uint8_t> left(static_cast<size_t>(o.width) * o.height, 0);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width / 2; ++x) left[static_cast<size_t>(y) * o.width + x] = 255;
  const nv_image mask{o.width, o.height, o.width, NV_PIXEL_GRAY8, left.data()};
  check(gray_img, &mask, 0, "left-half mask");

  void* h2 = nullptr;
  EXPECT_EQ(vt.create(o.valid_config_yaml.c_str(), &h2), NV_OK);
  vt.destroy(h);
  if (h2 != nullptr) {
    nv_features f2{};
    EXPECT_EQ(vt.detect_describe(h2, &gray_img, nullptr, 0, &f2), NV_OK) << vt.last_error(h2);
  }
  vt.destroy(h2);
}

}  // namespace nerfvins::testkit
