#include "plugins/renderer_nerf/llff.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>

#include "plugins/renderer_nerf/keyframes.h"

namespace nerfvins::nerf {

namespace fs = std::filesystem;

Result<std::vector<LlffPose>> ReadLlffPoses(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError(path + ": cannot open");
  std::vector<char> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (data.size() < 10 || std::memcmp(data.data(), "\x93NUMPY", 6) != 0)
    return InvalidArgumentError(path + ": not a NumPy .npy file (bad magic)");
  const int major = static_cast<unsigned char>(data[6]);
  size_t header_len, offset;
  if (major == 1) {
    header_len = static_cast<unsigned char>(data[8]) | (static_cast<unsigned char>(data[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (data.size() < 12) return InvalidArgumentError(path + ": truncated .npy header");
    header_len = 0;
    for (int i = 0; i < 4; ++i)
      header_len |= static_cast<size_t>(static_cast<unsigned char>(data[8 + i])) << (8 * i);
    offset = 12;
  } else {
    return InvalidArgumentError(path + ": unsupported .npy version " + std::to_string(major));
  }
  if (data.size() < offset + header_len)
    return InvalidArgumentError(path + ": truncated .npy header");
  const std::string header(data.data() + offset, header_len);
  if (header.find("'descr': '<f8'") == std::string::npos)
    return InvalidArgumentError(path +
                                ": expected little-endian float64 ('<f8'), header: " + header);
  if (header.find("'fortran_order': False") == std::string::npos)
    return InvalidArgumentError(path + ": Fortran-ordered arrays are not supported");
  const size_t sp = header.find("'shape': (");
  if (sp == std::string::npos) return InvalidArgumentError(path + ": no shape in the .npy header");
  int rows = 0, cols = 0;
  if (std::sscanf(header.c_str() + sp, "'shape': (%d, %d)", &rows, &cols) != 2 || rows <= 0)
    return InvalidArgumentError(path + ": cannot parse the shape in '" + header + "'");
  if (cols != 17)
    return InvalidArgumentError(path + ": expected N x 17 (LLFF poses_bounds), got " +
                                std::to_string(rows) + " x " + std::to_string(cols));
  const size_t body = offset + header_len;
  if (data.size() < body + size_t(rows) * cols * 8)
    return InvalidArgumentError(path + ": truncated data (" + std::to_string(data.size() - body) +
                                " bytes for " + std::to_string(rows) + " x 17 doubles)");
  std::vector<LlffPose> poses(rows);
  for (int r = 0; r < rows; ++r) {
    double v[17];
    std::memcpy(v, data.data() + body + size_t(r) * 17 * 8, sizeof(v));
    LlffPose& p = poses[r];
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) p.R[i][j] = v[i * 5 + j];
      p.t[i] = v[i * 5 + 3];
    }
    p.h = v[4];
    p.w = v[9];
    p.f = v[14];
    p.near = v[15];
    p.far = v[16];
    for (double x : v)
      if (!std::isfinite(x))
        return InvalidArgumentError(path + ": row " + std::to_string(r) + " is not finite");
  }
  return poses;
}

Result<LlffConvertResult> ConvertLlff(const LlffConvertOptions& o) {
  NV_ASSIGN_OR_RETURN(std::vector<LlffPose> poses,
                      ReadLlffPoses((fs::path(o.input_dir) / "poses_bounds.npy").string()));
  const fs::path img_dir = fs::path(o.input_dir) / o.image_subdir;
  std::error_code ec;
  if (!fs::is_directory(img_dir, ec))
    return NotFoundError("LLFF image folder '" + img_dir.string() + "' does not exist");
  std::vector<fs::path> images;
  for (const auto& e : fs::directory_iterator(img_dir)) {
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") images.push_back(e.path());
  }
  std::sort(images.begin(), images.end());
  if (images.size() != poses.size())
    return InvalidArgumentError(img_dir.string() + ": " + std::to_string(images.size()) +
                                " images but " + std::to_string(poses.size()) +
                                " poses in poses_bounds.npy");
  fs::create_directories(fs::path(o.output_dir) / "images", ec);
  if (ec) return InternalError("cannot create '" + o.output_dir + "/images': " + ec.message());

  LlffConvertResult res;
  res.near_min = 1e300;
  std::vector<Keyframe> frames;
  for (size_t i = 0; i < poses.size(); ++i) {
    const LlffPose& p = poses[i];
    cv::Mat img = cv::imread(images[i].string(), cv::IMREAD_COLOR);
    if (img.empty()) return InvalidArgumentError("cannot decode '" + images[i].string() + "'");
    if (i == 0) {
      res.width = img.cols;
      res.height = img.rows;
    } else if (img.cols != res.width || img.rows != res.height) {
      return InvalidArgumentError("'" + images[i].string() +
                                  "' has a different size than the first image");
    }
    const double scale = img.cols / p.w;
    if (std::abs(img.rows / p.h - scale) > 0.01 * scale)
      return InvalidArgumentError("'" + images[i].string() +
                                  "': aspect ratio differs from the pose's (h, w)");
    Mat3 R;
    for (int r = 0; r < 3; ++r) {
      R(r, 0) = p.R[r][1];   // right
      R(r, 1) = p.R[r][0];   // down
      R(r, 2) = -p.R[r][2];  // forward
    }
    Keyframe kf;
    kf.index = static_cast<int>(i);
    kf.T_map_cam = SE3d(R, Vec3(p.t[0], p.t[1], p.t[2]));
    const double f = p.f * scale;
    auto cam = Camera::Create(img.cols, img.rows, f, f, 0.5 * img.cols - 0.5, 0.5 * img.rows - 0.5,
                              DistortionModel::kNone, Vec4::Zero());
    if (!cam.ok()) return cam.status();
    kf.camera = *cam;
    char name[64];
    std::snprintf(name, sizeof(name), "images/%06zu.png", i);
    kf.file_path = name;
    if (!cv::imwrite((fs::path(o.output_dir) / name).string(), img))
      return InternalError("cannot write '" + (fs::path(o.output_dir) / name).string() + "'");
    frames.push_back(kf);
    res.near_min = std::min(res.near_min, p.near);
    res.far_max = std::max(res.far_max, p.far);
  }
  res.frames = static_cast<int>(frames.size());
  NV_RETURN_IF_ERROR(
      WriteTransformsJson((fs::path(o.output_dir) / "transforms.json").string(), frames));
  return res;
}

}  // namespace nerfvins::nerf
