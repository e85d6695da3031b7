// The C ABI of the XFeat descriptor plugin (libnerfvins_descriptor_xfeat.so,
// name "xfeat"). See xfeat_extractor.h for the pipeline, README.md for the
// config keys and plugin_abi.h for the contract.
#include <cstring>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/plugin_helpers.hpp"
#include "nerfvins/sdk/abi_conversions.h"
#include "plugins/descriptor_xfeat/xfeat_extractor.h"

namespace nerfvins::xfeat {
namespace {

constexpr const char* kName = "xfeat";
constexpr const char* kVersion = "1.0.0";
constexpr const char* kDescription =
    "XFeat learned keypoints + 64-float descriptors (Potje et al. 2024) through OpenCV DNN; "
    "ONNX weights given by path (config key 'model')";

using sdk::ThrowIfError;

struct Instance : sdk::InstanceBase {
  std::unique_ptr<XfeatExtractor> extractor;
  std::vector<nv_keypoint> keypoints;
  cv::Mat descriptors;
};

std::unique_ptr<XfeatExtractor> Load(const XfeatOptions& o) {
  Result<std::unique_ptr<XfeatExtractor>> x = XfeatExtractor::Create(o);
  if (!x.ok()) ThrowIfError(x.status());
  return std::move(x).value();
}

nv_status Create(const char* config_yaml, void** out_handle) {
  return sdk::Create<Instance>(out_handle, [&] {
    sdk::CheckNotNull(config_yaml, "config_yaml");
    XfeatOptions o;
    ThrowIfError(ApplyOptionsYaml(config_yaml, &o));
    auto self = std::make_unique<Instance>();
    self->extractor = Load(o);
    return self;
  });
}

nv_status Configure(void* handle, const char* config_yaml) {
  return sdk::Call<Instance>(handle, [&](Instance& self) {
    sdk::CheckNotNull(config_yaml, "config_yaml");
    XfeatOptions o = self.extractor->options();
    ThrowIfError(ApplyOptionsYaml(config_yaml, &o));
    // A new model or input size needs a new network; the rest is applied in place.
    if (!self.extractor->UpdateOptions(o)) self.extractor = Load(o);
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
    cv::Mat mask_view;
    if (const nv_image* m = sdk::CheckMask(mask, img))
      mask_view = cv::Mat(m->height, m->width, CV_8UC1, const_cast<uint8_t*>(m->data),
                          static_cast<size_t>(m->stride));
    Result<XfeatFeatures> f = self.extractor->Extract(view, mask_view, max_features);
    if (!f.ok()) ThrowIfError(f.status());
    sdk::ToNvKeypoints(f->keypoints, &self.keypoints);
    self.descriptors = f->descriptors;
    out->count = static_cast<int32_t>(self.keypoints.size());
    out->keypoints = self.keypoints.empty() ? nullptr : self.keypoints.data();
    out->descriptor_size = XfeatExtractor::kDescriptorSize;
    out->descriptor_type = NV_DESC_F32;
    out->norm_type = NV_NORM_L2;
    out->descriptors = self.descriptors.empty() ? nullptr : self.descriptors.data;
  });
}

const nv_descriptor_vtable_v1 kVtable = {Create, sdk::Destroy, Configure, DetectDescribe,
                                         sdk::LastError};

}  // namespace

NV_PLUGIN_DEFINE_ENTRY_V1(sdk::DescriptorPluginInfo(kName, kVersion, kDescription, &kVtable))

}  // namespace nerfvins::xfeat
