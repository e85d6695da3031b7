// Conversions between the plugin C ABI value types (plugin_abi.h) and the
// project's C++ types, as the plugin host adapters use them. The camera, pose
// and status conversions are the plugin SDK's (nerfvins/sdk/abi_conversions.h:
// ToNvCamera / FromNvCamera, ToNvPose / FromNvPose, FromNvStatus / ToNvStatus),
// so the host and the plugins convert the same way; this header adds the
// OpenCV image views the host passes to descriptor plugins.
#pragma once

#include <opencv2/core.hpp>

#include "nerfvins/plugin_abi.h"
#include "nerfvins/sdk/abi_conversions.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins {

/// A non-owning nv_image view of a CV_8UC1 (GRAY8) or CV_8UC3 (RGB8) image.
/// The view is valid while `image` is. Fails naming `what` for other types,
/// empty images or rows whose stride does not fit in int32.
Result<nv_image> ToNvImageView(const cv::Mat& image, const std::string& what = "image");

}  // namespace nerfvins
