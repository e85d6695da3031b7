// descriptor_patch: a minimal but complete NeRF-VINS descriptor plugin
// (libnerfvins_descriptor_patch.so), built out of tree against the installed
// SDK (docs/PLUGINS.md walks through it).
//
// Keypoints: the nodes of a regular grid (`step` px apart, starting at
// border + step / 2 so that every 16x16 patch lies inside the image) whose
// centre the mask allows, scored by the patch's intensity standard deviation
// (the response); patches below `min_contrast` grey levels are skipped and
// the strongest max_features are kept (ties by grid order).
// Descriptor: the 16x16 grey patch around the keypoint (pixels
// x - 8 .. x + 7, y - 8 .. y + 7), averaged over 2x2 cells to 8x8 = 64 values,
// minus their mean and scaled to unit L2 norm: 64 float32, NV_NORM_L2. So the
// squared L2 distance of two descriptors is 2 - 2 * (their normalized
// cross-correlation), and descriptors do not change under affine brightness
// changes a * I + b (a > 0).
//
// Options (YAML mapping; every key optional; unknown keys are errors):
//   step: 12             # grid spacing, px, in [4, 256]
//   max_features: 1000   # default cap when detect_describe gets max_features <= 0, >= 1
//   min_contrast: 2.0    # grey levels (patch standard deviation), >= 0
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"

namespace {

namespace sdk = nerfvins::sdk;

constexpr int kHalf = 8;   // patch = [-kHalf, kHalf) around the keypoint
constexpr int kCells = 8;  // 8x8 cells of 2x2 pixels
constexpr int kDims = kCells * kCells;

struct Options {
  int step = 12;
  int max_features = 1000;
  double min_contrast = 2.0;
};

[[noreturn]] void Invalid(const std::string& message) {
  sdk::Fail(NV_ERR_INVALID_ARGUMENT, "patch config: " + message);
}

int ReadInt(const YAML::Node& value, const std::string& key, int lo, int hi) {
  int v = 0;
  if (!value.IsScalar() || !YAML::convert<int>::decode(value, v))
    Invalid(key + " must be an integer");
  if (v < lo || v > hi)
    Invalid(key + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
            std::to_string(v));
  return v;
}

void ApplyYaml(const char* yaml, Options* options) {
  sdk::CheckNotNull(yaml, "config_yaml");
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    Invalid(std::string("invalid YAML: ") + e.what());
  }
  if (!root || root.IsNull()) return;
  if (!root.IsMap()) Invalid("must be a YAML mapping");
  Options o = *options;
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    if (key == "step") {
      o.step = ReadInt(kv.second, key, 4, 256);
    } else if (key == "max_features") {
      o.max_features = ReadInt(kv.second, key, 1, 1 << 20);
    } else if (key == "min_contrast") {
      double v = 0;
      if (!kv.second.IsScalar() || !YAML::convert<double>::decode(kv.second, v) ||
          !std::isfinite(v) || v < 0)
        Invalid("min_contrast must be a finite number >= 0");
      o.min_contrast = v;
    } else {
      Invalid("unknown key '" + key + "' (expected step, max_features, min_contrast)");
    }
  }
  *options = o;
}

struct Patch : sdk::InstanceBase {
  Options options;
  std::vector<uint8_t> gray;
  std::vector<nv_keypoint> keypoints;
  std::vector<float> descriptors;
};

void ApplyConfig(Patch& self, const char* config_yaml) { ApplyYaml(config_yaml, &self.options); }

nv_status DetectDescribe(void* handle, const nv_image* image, const nv_image* mask,
                         int32_t max_features, nv_features* out) {
  return sdk::Call<Patch>(handle, [&](Patch& self) {
    sdk::CheckNotNull(out, "out");
    const nv_image& img = sdk::CheckImage(image, "image");
    sdk::CheckMask(mask, img);  // NULL, or GRAY8 of the image's size
    // Grey copy (Rec. 601 weights for RGB).
    const int w = img.width, h = img.height;
    self.gray.resize(static_cast<size_t>(w) * h);
    for (int y = 0; y < h; ++y) {
      const uint8_t* row = img.data + static_cast<size_t>(y) * img.stride;
      uint8_t* dst = &self.gray[static_cast<size_t>(y) * w];
      for (int x = 0; x < w; ++x)
        dst[x] = img.format == NV_PIXEL_GRAY8
                     ? row[x]
                     : static_cast<uint8_t>(
                           (299 * row[3 * x] + 587 * row[3 * x + 1] + 114 * row[3 * x + 2] + 500) /
                           1000);
    }

    struct Candidate {
      float response;
      int x, y;
      float desc[kDims];
    };
    std::vector<Candidate> candidates;
    const int step = self.options.step;
    for (int y = kHalf + step / 2; y + kHalf <= h; y += step) {
      for (int x = kHalf + step / 2; x + kHalf <= w; x += step) {
        if (mask != nullptr && mask->data[static_cast<size_t>(y) * mask->stride + x] == 0) continue;
        Candidate c{};
        c.x = x;
        c.y = y;
        double sum = 0, sum2 = 0;
        for (int cy = 0; cy < kCells; ++cy)
          for (int cx = 0; cx < kCells; ++cx) {
            double cell = 0;
            for (int dy = 0; dy < 2; ++dy)
              for (int dx = 0; dx < 2; ++dx) {
                const double v = self.gray[static_cast<size_t>(y - kHalf + 2 * cy + dy) * w + x -
                                           kHalf + 2 * cx + dx];
                cell += v;
                sum += v;
                sum2 += v * v;
              }
            c.desc[cy * kCells + cx] = static_cast<float>(cell / 4.0);
          }
        const double n = 4.0 * kDims;
        const double sd = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
        if (sd < self.options.min_contrast || sd <= 0) continue;
        double mean = 0;
        for (float v : c.desc) mean += v;
        mean /= kDims;
        double norm2 = 0;
        for (float& v : c.desc) {
          v = static_cast<float>(v - mean);
          norm2 += static_cast<double>(v) * v;
        }
        if (!(norm2 > 1e-12)) continue;  // contrast only inside the 2x2 cells
        const float inv = static_cast<float>(1.0 / std::sqrt(norm2));
        for (float& v : c.desc) v *= inv;
        c.response = static_cast<float>(sd);
        candidates.push_back(c);
      }
    }
    std::stable_sort(
        candidates.begin(), candidates.end(),
        [](const Candidate& a, const Candidate& b) { return a.response > b.response; });
    const int limit = max_features > 0 ? max_features : self.options.max_features;
    if (static_cast<int>(candidates.size()) > limit) candidates.resize(limit);

    self.keypoints.clear();
    self.descriptors.clear();
    self.keypoints.reserve(candidates.size());
    self.descriptors.reserve(candidates.size() * kDims);
    for (const Candidate& c : candidates) {
      nv_keypoint k{};
      k.x = static_cast<float>(c.x);
      k.y = static_cast<float>(c.y);
      k.size = static_cast<float>(2 * kHalf);
      k.angle = -1.0f;  // not oriented
      k.response = c.response;
      k.octave = 0;
      self.keypoints.push_back(k);
      self.descriptors.insert(self.descriptors.end(), c.desc, c.desc + kDims);
    }
    out->count = static_cast<int32_t>(self.keypoints.size());
    out->keypoints = self.keypoints.data();
    out->descriptor_size = kDims;
    out->descriptor_type = NV_DESC_F32;
    out->norm_type = NV_NORM_L2;
    out->descriptors = self.descriptors.data();
  });
}

constexpr auto kCreate = sdk::CreateConfigured<Patch, ApplyConfig>;
constexpr auto kConfigure = sdk::Reconfigure<Patch, ApplyConfig>;
const nv_descriptor_vtable_v1 kVtable = {kCreate, sdk::Destroy, kConfigure, DetectDescribe,
                                         sdk::LastError};

}  // namespace

// The name must match the file name libnerfvins_descriptor_patch.so.
NV_PLUGIN_DEFINE_ENTRY_V1(sdk::DescriptorPluginInfo(
    "patch", "1.0.0",
    "example: grid keypoints + normalized 8x8 patch descriptors (examples/plugin_minimal)",
    &kVtable))
