// Test plugin: a small but real descriptor, used to test the host's
// descriptor adapter and the contract test kit without depending on the
// production descriptor plugins.
//
// Keypoints: the centres of a regular grid (config `step`, px) whose 15x15
// patch lies inside the image and whose centre the mask allows, scored by the
// patch's intensity standard deviation (response); the strongest
// max_features are kept (ties by position). Patches with zero contrast are
// skipped. Descriptor: 256 binary intensity comparisons of fixed
// pseudo-random point pairs in the patch (32 bytes, Hamming norm).
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"

namespace {

namespace sdk = nerfvins::sdk;

constexpr int kRadius = 7;
constexpr int kBytes = 32;

struct Options {
  int step = 16;
  int max_features = 500;
};

struct Pair {
  int dx1, dy1, dx2, dy2;
};

const std::vector<Pair>& Pairs() {
  static const std::vector<Pair> pairs = [] {
    std::vector<Pair> p;
    uint32_t s = 12345u;
    auto next = [&] {
      s = s * 1664525u + 1013904223u;
      return static_cast<int>((s >> 16) % (2 * kRadius + 1)) - kRadius;
    };
    for (int i = 0; i < kBytes * 8; ++i) p.push_back({next(), next(), next(), next()});
    return p;
  }();
  return pairs;
}

void ApplyYaml(const char* yaml, Options* o) {
  sdk::CheckNotNull(yaml, "config_yaml");
  YAML::Node n;
  try {
    n = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    sdk::Fail(NV_ERR_INVALID_ARGUMENT, std::string("testgrid config: invalid YAML: ") + e.what());
  }
  if (!n || n.IsNull()) return;
  if (!n.IsMap()) sdk::Fail(NV_ERR_INVALID_ARGUMENT, "testgrid config must be a YAML mapping");
  Options r = *o;
  for (const auto& kv : n) {
    const std::string key = kv.first.as<std::string>();
    int v = 0;
    if (key != "step" && key != "max_features")
      sdk::Fail(NV_ERR_INVALID_ARGUMENT, "testgrid config: unknown key '" + key + "'");
    if (!kv.second.IsScalar() || !YAML::convert<int>::decode(kv.second, v))
      sdk::Fail(NV_ERR_INVALID_ARGUMENT, "testgrid config: " + key + " must be an integer");
    if (key == "step") {
      if (v < 1 || v > 1024)
        sdk::Fail(NV_ERR_INVALID_ARGUMENT, "testgrid config: step must be in [1, 1024]");
      r.step = v;
    } else {
      if (v < 1) sdk::Fail(NV_ERR_INVALID_ARGUMENT, "testgrid config: max_features must be >= 1");
      r.max_features = v;
    }
  }
  *o = r;
}

struct TestGrid : sdk::InstanceBase {
  Options options;
  std::vector<uint8_t> gray;
  std::vector<nv_keypoint> keypoints;
  std::vector<uint8_t> descriptors;
};

void ApplyConfig(TestGrid& self, const char* yaml) { ApplyYaml(yaml, &self.options); }

nv_status Detect(void* h, const nv_image* image, const nv_image* mask, int32_t max_features,
                 nv_features* out) {
  return sdk::Call<TestGrid>(h, [&](TestGrid& self) {
    sdk::CheckNotNull(out, "out");
    const nv_image& img = sdk::CheckImage(image, "image");
    if (mask != nullptr) {
      sdk::CheckImage(mask, "mask", 1u << NV_PIXEL_GRAY8);
      if (mask->width != img.width || mask->height != img.height)
        sdk::Fail(NV_ERR_INVALID_ARGUMENT, "mask size differs from the image size");
    }
    const int w = img.width, hgt = img.height;
    self.gray.resize(static_cast<size_t>(w) * hgt);
    for (int y = 0; y < hgt; ++y) {
      const uint8_t* row = img.data + static_cast<size_t>(y) * img.stride;
      for (int x = 0; x < w; ++x)
        self.gray[y * w + x] =
            img.format == NV_PIXEL_GRAY8
                ? row[x]
                : static_cast<uint8_t>(
                      (row[3 * x] * 77 + row[3 * x + 1] * 150 + row[3 * x + 2] * 29) >> 8);
    }
    struct Cand {
      float response;
      int x, y;
    };
    std::vector<Cand> cands;
    const int step = self.options.step;
    for (int y = kRadius + step / 2; y < hgt - kRadius; y += step) {
      for (int x = kRadius + step / 2; x < w - kRadius; x += step) {
        if (mask && mask->data[static_cast<size_t>(y) * mask->stride + x] == 0) continue;
        double s = 0, s2 = 0;
        for (int dy = -kRadius; dy <= kRadius; ++dy)
          for (int dx = -kRadius; dx <= kRadius; ++dx) {
            const double v = self.gray[(y + dy) * w + x + dx];
            s += v;
            s2 += v * v;
          }
        const double n = (2 * kRadius + 1) * (2 * kRadius + 1);
        const double sd = std::sqrt(std::max(0.0, s2 / n - (s / n) * (s / n)));
        if (sd > 0.5) cands.push_back({static_cast<float>(sd), x, y});
      }
    }
    std::stable_sort(cands.begin(), cands.end(),
                     [](const Cand& a, const Cand& b) { return a.response > b.response; });
    const int limit = max_features > 0 ? max_features : self.options.max_features;
    if (static_cast<int>(cands.size()) > limit) cands.resize(limit);
    self.keypoints.clear();
    self.descriptors.assign(cands.size() * kBytes, 0);
    for (size_t i = 0; i < cands.size(); ++i) {
      const Cand& c = cands[i];
      self.keypoints.push_back({static_cast<float>(c.x), static_cast<float>(c.y),
                                static_cast<float>(2 * kRadius + 1), -1.0f, c.response, 0});
      const auto& pairs = Pairs();
      for (size_t b = 0; b < pairs.size(); ++b) {
        const Pair& p = pairs[b];
        if (self.gray[(c.y + p.dy1) * w + c.x + p.dx1] < self.gray[(c.y + p.dy2) * w + c.x + p.dx2])
          self.descriptors[i * kBytes + b / 8] |= static_cast<uint8_t>(1u << (b % 8));
      }
    }
    out->count = static_cast<int32_t>(self.keypoints.size());
    out->keypoints = self.keypoints.data();
    out->descriptor_size = kBytes;
    out->descriptor_type = NV_DESC_U8;
    out->norm_type = NV_NORM_HAMMING;
    out->descriptors = self.descriptors.data();
  });
}

constexpr auto kCreate = sdk::CreateConfigured<TestGrid, ApplyConfig>;
constexpr auto kConfigure = sdk::Reconfigure<TestGrid, ApplyConfig>;
const nv_descriptor_vtable_v1 kVtable = {kCreate, sdk::Destroy, kConfigure, Detect, sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::DescriptorPluginInfo(
    "testgrid", "0.0.1", "test plugin (plugins/testing): grid keypoints + binary patch descriptor",
    &kVtable))
