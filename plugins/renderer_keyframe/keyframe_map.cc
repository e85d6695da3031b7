#include "plugins/renderer_keyframe/keyframe_map.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

namespace nerfvins::keyframe {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const Mat4& GlFlip() {
  static const Mat4 flip = Vec4(1.0, -1.0, -1.0, 1.0).asDiagonal();
  return flip;
}

/// A number at `key` of `obj`, else of `fallback` (may be NULL), else absent.
Result<std::optional<double>> Number(const json& obj, const json* fallback, const std::string& key,
                                     const std::string& where) {
  const json* src = nullptr;
  std::string path;
  if (obj.is_object() && obj.contains(key)) {
    src = &obj[key];
    path = where + "." + key;
  } else if (fallback != nullptr && fallback->contains(key)) {
    src = &(*fallback)[key];
    path = key;
  }
  if (src == nullptr) return std::optional<double>();
  if (!src->is_number())
    return InvalidArgumentError("transforms.json: " + path + ": expected a number, found " +
                                src->dump());
  const double v = src->get<double>();
  if (!std::isfinite(v)) return InvalidArgumentError("transforms.json: " + path + ": not finite");
  return std::optional<double>(v);
}

Result<Camera> ReadCamera(const json& frame, const json& root, const std::string& where) {
  auto num = [&](const std::string& key) { return Number(frame, &root, key, where); };
  NV_ASSIGN_OR_RETURN(auto w, num("w"));
  NV_ASSIGN_OR_RETURN(auto h, num("h"));
  NV_ASSIGN_OR_RETURN(auto fx, num("fl_x"));
  NV_ASSIGN_OR_RETURN(auto fy, num("fl_y"));
  NV_ASSIGN_OR_RETURN(auto cx, num("cx"));
  NV_ASSIGN_OR_RETURN(auto cy, num("cy"));
  if (!w || !h || !fx)
    return InvalidArgumentError("transforms.json: " + where +
                                ": the camera needs w, h and fl_x (top level or per frame)");
  if (*w != std::floor(*w) || *h != std::floor(*h) || *w < 1 || *h < 1)
    return InvalidArgumentError("transforms.json: " + where +
                                ": w and h must be positive integers");
  std::string model_name = "PINHOLE";
  const json* model_node = frame.contains("camera_model")  ? &frame["camera_model"]
                           : root.contains("camera_model") ? &root["camera_model"]
                                                           : nullptr;
  if (model_node != nullptr) {
    if (!model_node->is_string())
      return InvalidArgumentError("transforms.json: camera_model must be a string");
    model_name = model_node->get<std::string>();
  } else if (frame.contains("k1") || root.contains("k1")) {
    model_name = "OPENCV";
  }
  DistortionModel model;
  std::vector<std::string> keys;
  if (model_name == "OPENCV") {
    model = DistortionModel::kRadtan;
    keys = {"k1", "k2", "p1", "p2"};
  } else if (model_name == "OPENCV_FISHEYE") {
    model = DistortionModel::kEquidistant;
    keys = {"k1", "k2", "k3", "k4"};
  } else if (model_name == "PINHOLE" || model_name == "SIMPLE_PINHOLE") {
    model = DistortionModel::kNone;
  } else {
    return InvalidArgumentError("transforms.json: camera_model '" + model_name +
                                "' is not supported (OPENCV, OPENCV_FISHEYE, PINHOLE)");
  }
  Vec4 d = Vec4::Zero();
  for (size_t i = 0; i < keys.size(); ++i) {
    NV_ASSIGN_OR_RETURN(auto v, num(keys[i]));
    if (v) d[static_cast<int>(i)] = *v;
  }
  const int wi = static_cast<int>(*w), hi = static_cast<int>(*h);
  Result<Camera> cam = Camera::Create(wi, hi, *fx, fy ? *fy : *fx, cx ? *cx : 0.5 * (wi - 1),
                                      cy ? *cy : 0.5 * (hi - 1), model, d);
  if (!cam.ok()) return cam.status().WithContext("transforms.json: " + where);
  return cam;
}

Result<Mat4> ReadMatrix(const json& node, const std::string& where) {
  if (!node.is_array() || node.size() != 4)
    return InvalidArgumentError("transforms.json: " + where + ": expected 4 rows of 4 numbers");
  Mat4 M;
  for (int r = 0; r < 4; ++r) {
    const json& row = node[r];
    if (!row.is_array() || row.size() != 4)
      return InvalidArgumentError("transforms.json: " + where + "[" + std::to_string(r) +
                                  "]: expected 4 numbers");
    for (int c = 0; c < 4; ++c) {
      if (!row[c].is_number())
        return InvalidArgumentError("transforms.json: " + where + "[" + std::to_string(r) + "][" +
                                    std::to_string(c) + "]: expected a number");
      M(r, c) = row[c].get<double>();
    }
  }
  if (!M.allFinite()) return InvalidArgumentError("transforms.json: " + where + ": not finite");
  return M;
}

}  // namespace

Result<SE3d> FromTransformMatrix(const Mat4& M) {
  if (!M.allFinite()) return InvalidArgumentError("transform_matrix is not finite");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    return InvalidArgumentError("transform_matrix: the last row must be (0, 0, 0, 1)");
  const Mat4 T = M * GlFlip();
  const Mat3 R = T.block<3, 3>(0, 0);
  const double ortho = (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff();
  if (ortho > 1e-6 || std::abs(R.determinant() - 1.0) > 1e-6) {
    std::ostringstream os;
    os << "transform_matrix: the rotation is not orthonormal with det +1 (|R^T R - I| = " << ortho
       << ", det " << R.determinant() << ")";
    return InvalidArgumentError(os.str());
  }
  return SE3d(Quat(R).normalized(), Vec3(T.block<3, 1>(0, 3)));
}

Mat4 ToTransformMatrix(const SE3d& T_map_cam) { return T_map_cam.matrix() * GlFlip(); }

Result<KeyframeMap> LoadKeyframeMap(const std::string& map_dir) {
  std::error_code ec;
  if (!fs::is_directory(map_dir, ec))
    return NotFoundError("keyframe map: folder '" + map_dir + "' not found");
  const fs::path path = fs::path(map_dir) / "transforms.json";
  std::ifstream in(path);
  if (!in)
    return NotFoundError("keyframe map: '" + path.string() +
                         "' not found (a map folder holds transforms.json + images, see "
                         "docs/MAP_FORMAT.md)");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    return InvalidArgumentError("keyframe map: '" + path.string() +
                                "' is not valid JSON: " + e.what());
  }
  if (!root.is_object()) return InvalidArgumentError("transforms.json: the root must be an object");
  if (!root.contains("frames") || !root["frames"].is_array())
    return InvalidArgumentError("transforms.json: 'frames' (a list) is missing");
  KeyframeMap map;
  map.map_dir = map_dir;
  const json& frames = root["frames"];
  if (frames.empty()) return InvalidArgumentError("transforms.json: 'frames' is empty");
  try {
    for (size_t i = 0; i < frames.size(); ++i) {
      const std::string where = "frames[" + std::to_string(i) + "]";
      const json& f = frames[i];
      if (!f.is_object())
        return InvalidArgumentError("transforms.json: " + where + " is not an object");
      Keyframe k;
      k.index = static_cast<int>(i);
      if (!f.contains("file_path") || !f["file_path"].is_string())
        return InvalidArgumentError("transforms.json: " + where +
                                    ".file_path (a string) is missing");
      k.file_path = f["file_path"].get<std::string>();
      const fs::path p = fs::path(k.file_path).is_absolute() ? fs::path(k.file_path)
                                                             : fs::path(map_dir) / k.file_path;
      k.image_path = p.lexically_normal().string();
      if (!fs::is_regular_file(p, ec))
        return NotFoundError("transforms.json: " + where + ".file_path: image '" + k.image_path +
                             "' not found");
      if (f.contains("timestamp_ns")) {
        if (!f["timestamp_ns"].is_number_integer())
          return InvalidArgumentError("transforms.json: " + where +
                                      ".timestamp_ns: expected an integer");
        k.timestamp_ns = f["timestamp_ns"].get<int64_t>();
      }
      if (!f.contains("transform_matrix"))
        return InvalidArgumentError("transforms.json: " + where + ".transform_matrix is missing");
      NV_ASSIGN_OR_RETURN(const Mat4 M,
                          ReadMatrix(f["transform_matrix"], where + ".transform_matrix"));
      Result<SE3d> T = FromTransformMatrix(M);
      if (!T.ok()) return T.status().WithContext("transforms.json: " + where);
      k.T_map_cam = *T;
      NV_ASSIGN_OR_RETURN(k.camera, ReadCamera(f, root, where));
      map.keyframes.push_back(std::move(k));
    }
  } catch (const json::exception& e) {
    return InvalidArgumentError("transforms.json: " + std::string(e.what()));
  }
  return map;
}

Selection SelectKeyframe(const std::vector<Keyframe>& keyframes, const SE3d& T_map_render,
                         const SelectionWeights& w) {
  Selection best;
  const Vec3 p = T_map_render.p();
  const Vec3 z = T_map_render.R().col(2);
  const double max_angle = w.max_angle_deg * 3.14159265358979323846 / 180.0;
  for (size_t i = 0; i < keyframes.size(); ++i) {
    const double d = (keyframes[i].T_map_cam.p() - p).norm();
    const Vec3 zk = keyframes[i].T_map_cam.R().col(2);
    const double a = std::atan2(zk.cross(z).norm(), zk.dot(z));
    if (a > max_angle) continue;
    if (w.max_distance_m > 0.0 && d > w.max_distance_m) continue;
    const double s = w.translation_weight * d + w.rotation_weight * a;
    if (best.keyframe < 0 || s < best.score) {
      best.keyframe = static_cast<int>(i);
      best.score = s;
      best.distance_m = d;
      best.angle_rad = a;
    }
  }
  return best;
}

Result<cv::Mat> LoadKeyframeImage(const Keyframe& k) {
  cv::Mat bgr;
  try {
    bgr = cv::imread(k.image_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return DataLossError("keyframe " + std::to_string(k.index) + ": cannot decode '" +
                         k.image_path + "': " + e.what());
  }
  if (bgr.empty())
    return DataLossError("keyframe " + std::to_string(k.index) + ": cannot decode '" +
                         k.image_path + "'");
  if (bgr.cols != k.camera.width() || bgr.rows != k.camera.height())
    return DataLossError("keyframe " + std::to_string(k.index) + ": '" + k.image_path + "' is " +
                         std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                         " but transforms.json gives its camera as " +
                         std::to_string(k.camera.width()) + "x" +
                         std::to_string(k.camera.height()));
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace nerfvins::keyframe
