// The C ABI of the OpenCV descriptor plugins. This file is compiled once per
// plugin (CMakeLists.txt) with NERFVINS_CV_ALGORITHM set to the short name
// ("orb", "akaze", "brisk", "kaze", "sift"), giving
// libnerfvins_descriptor_<name>.so, whose reported name is that short name
// and whose algorithm is that OpenCV detector + descriptor. See README.md for
// the config keys and plugin_abi.h for the contract.
#include <cstring>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "plugins/descriptor_opencv/opencv_features.h"

#ifndef NERFVINS_CV_ALGORITHM
#error "NERFVINS_CV_ALGORITHM must name the algorithm (orb, akaze, brisk, kaze, sift)"
#endif

namespace nerfvins::cvfeatures {
namespace {

constexpr const char* kName = NERFVINS_CV_ALGORITHM;
constexpr const char* kVersion = "1.0.0";
constexpr const char* kDescription =
    "OpenCV " NERFVINS_CV_ALGORITHM
    " keypoints + descriptors (cv::Feature2D), strongest "
    "max_features by response; YAML config of the OpenCV parameters (README.md)";

using sdk::ThrowIfError;

Algorithm PluginAlgorithm() {
  Result<Algorithm> a = ParseAlgorithm(kName);
  ThrowIfError(a.status().ok() ? Status::Ok() : a.status());
  return *a;
}

struct Instance : sdk::InstanceBase {
  std::unique_ptr<FeatureExtractor> extractor;
  cv::Mat gray;  // conversion buffer for RGB input
  std::vector<nv_keypoint> keypoints;
  cv::Mat descriptors;
};

/// Applies a config document on top of `current`; all-or-nothing.
std::unique_ptr<FeatureExtractor> MakeExtractor(const FeatureOptions& current, const char* yaml) {
  sdk::CheckNotNull(yaml, "config_yaml");
  FeatureOptions o = current;
  ThrowIfError(ApplyOptionsYaml(yaml, &o));
  Result<std::unique_ptr<FeatureExtractor>> e = FeatureExtractor::Create(o);
  if (!e.ok()) ThrowIfError(e.status());
  return std::move(e).value();
}

nv_status Create(const char* config_yaml, void** out_handle) {
  return sdk::Create<Instance>(out_handle, [&] {
    auto self = std::make_unique<Instance>();
    FeatureOptions defaults;
    defaults.algorithm = PluginAlgorithm();
    self->extractor = MakeExtractor(defaults, config_yaml);
    return self;
  });
}

nv_status Configure(void* handle, const char* config_yaml) {
  return sdk::Call<Instance>(handle, [&](Instance& self) {
    self.extractor = MakeExtractor(self.extractor->options(), config_yaml);
  });
}

nv_status DetectDescribe(void* handle, const nv_image* image, const nv_image* mask,
                         int32_t max_features, nv_features* out) {
  return sdk::Call<Instance>(handle, [&](Instance& self) {
    sdk::CheckNotNull(out, "out");
    std::memset(out, 0, sizeof(*out));
    const nv_image& img = sdk::CheckImage(image, "image");
    const cv::Mat view(img.height, img.width, img.format == NV_PIXEL_RGB8 ? CV_8UC3 : CV_8UC1,
                       const_cast<uint8_t*>(img.data), static_cast<size_t>(img.stride));
    cv::Mat gray = view;
    if (img.format == NV_PIXEL_RGB8) {
      cv::cvtColor(view, self.gray, cv::COLOR_RGB2GRAY);
      gray = self.gray;
    }
    cv::Mat mask_view;
    if (const nv_image* m = sdk::CheckMask(mask, img))
      mask_view = cv::Mat(m->height, m->width, CV_8UC1, const_cast<uint8_t*>(m->data),
                          static_cast<size_t>(m->stride));
    Result<Features> f = self.extractor->Extract(gray, mask_view, max_features);
    if (!f.ok()) ThrowIfError(f.status());
    sdk::ToNvKeypoints(f->keypoints, &self.keypoints);
    self.descriptors = f->descriptors.isContinuous() ? f->descriptors : f->descriptors.clone();
    out->count = static_cast<int32_t>(self.keypoints.size());
    out->keypoints = self.keypoints.empty() ? nullptr : self.keypoints.data();
    out->descriptor_size = f->descriptor_size;
    out->descriptor_type = f->descriptor_type == CV_8U ? NV_DESC_U8 : NV_DESC_F32;
    out->norm_type = f->norm_type == cv::NORM_HAMMING ? NV_NORM_HAMMING : NV_NORM_L2;
    out->descriptors = self.descriptors.empty() ? nullptr : self.descriptors.data;
  });
}

const nv_descriptor_vtable_v1 kVtable = {Create, sdk::Destroy, Configure, DetectDescribe,
                                         sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::DescriptorPluginInfo(kName, kVersion, kDescription, &kVtable))

}  // namespace nerfvins::cvfeatures
