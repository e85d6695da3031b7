#include "plugins/renderer_mesh/texture.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>

namespace nerfvins::mesh {

Result<TextureWrap> ParseTextureWrap(const std::string& s) {
  if (s == "repeat") return TextureWrap::kRepeat;
  if (s == "clamp") return TextureWrap::kClamp;
  return InvalidArgumentError("'" + s + "' is not a texture wrap mode (repeat | clamp)");
}

Result<TextureFilter> ParseTextureFilter(const std::string& s) {
  if (s == "trilinear") return TextureFilter::kTrilinear;
  if (s == "bilinear") return TextureFilter::kBilinear;
  if (s == "nearest") return TextureFilter::kNearest;
  return InvalidArgumentError("'" + s +
                              "' is not a texture filter (trilinear | bilinear | nearest)");
}

Result<std::shared_ptr<const Texture>> Texture::Load(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return NotFoundError("texture file '" + path + "' not found");
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return DataLossError("cannot decode texture '" + path + "': " + e.what());
  }
  if (img.empty()) return DataLossError("cannot decode texture '" + path + "' (not a PNG/JPEG?)");
  if (img.depth() != CV_8U)
    return InvalidArgumentError("texture '" + path + "' must be 8-bit per channel");
  cv::Mat rgb;
  switch (img.channels()) {
    case 1:
      cv::cvtColor(img, rgb, cv::COLOR_GRAY2RGB);
      break;
    case 3:
      cv::cvtColor(img, rgb, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(img, rgb, cv::COLOR_BGRA2RGB);
      break;
    default:
      return InvalidArgumentError("texture '" + path + "' has " + std::to_string(img.channels()) +
                                  " channels (expected 1, 3 or 4)");
  }
  if (!rgb.isContinuous()) rgb = rgb.clone();
  return std::shared_ptr<const Texture>(FromRgb(rgb.data, rgb.cols, rgb.rows));
}

std::shared_ptr<const Texture> Texture::FromRgb(const uint8_t* rgb, int width, int height) {
  auto t = std::make_shared<Texture>();
  Level L;
  L.w = width;
  L.h = height;
  L.wf = static_cast<float>(width);
  L.hf = static_cast<float>(height);
  L.texels.resize(static_cast<size_t>(width) * height);
  for (size_t i = 0; i < L.texels.size(); ++i)
    L.texels[i] = static_cast<uint32_t>(rgb[3 * i]) | (static_cast<uint32_t>(rgb[3 * i + 1]) << 8) |
                  (static_cast<uint32_t>(rgb[3 * i + 2]) << 16);
  t->levels_.push_back(std::move(L));
  t->BuildMipmaps();
  return t;
}

void Texture::BuildMipmaps() {
  while (levels_.back().w > 1 || levels_.back().h > 1) {
    const Level& src = levels_.back();
    cv::Mat s(src.h, src.w, CV_8UC4, const_cast<uint32_t*>(src.texels.data()));
    Level dst;
    dst.w = std::max(1, src.w / 2);
    dst.h = std::max(1, src.h / 2);
    dst.wf = static_cast<float>(dst.w);
    dst.hf = static_cast<float>(dst.h);
    dst.texels.resize(static_cast<size_t>(dst.w) * dst.h);
    cv::Mat d(dst.h, dst.w, CV_8UC4, dst.texels.data());
    cv::resize(s, d, d.size(), 0, 0, cv::INTER_AREA);
    levels_.push_back(std::move(dst));
  }
}

}  // namespace nerfvins::mesh
