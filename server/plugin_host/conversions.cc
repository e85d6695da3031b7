#include "server/plugin_host/conversions.h"

#include <limits>

namespace nerfvins {

Result<nv_image> ToNvImageView(const cv::Mat& image, const std::string& what) {
  if (image.empty()) return InvalidArgumentError(what + " is empty");
  if (image.dims != 2) return InvalidArgumentError(what + " must be a 2-D image");
  int format = 0;
  if (image.type() == CV_8UC1) {
    format = NV_PIXEL_GRAY8;
  } else if (image.type() == CV_8UC3) {
    format = NV_PIXEL_RGB8;
  } else {
    return InvalidArgumentError(what + " must be CV_8UC1 (gray) or CV_8UC3 (RGB), got type " +
                                std::to_string(image.type()) + " with " +
                                std::to_string(image.channels()) + " channel(s)");
  }
  if (image.step[0] > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
    return InvalidArgumentError(what + " row stride does not fit in int32");
  nv_image v{};
  v.width = image.cols;
  v.height = image.rows;
  v.stride = static_cast<int32_t>(image.step[0]);
  v.format = format;
  v.data = image.data;
  return v;
}

}  // namespace nerfvins
