#include "plugins/renderer_nerf/keyframes.h"

#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace nerfvins::nerf {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const Mat4& GlToCv() {
  static const Mat4 m = Vec4(1.0, -1.0, -1.0, 1.0).asDiagonal();
  return m;
}

// Reads a number at obj[key]; `where` names the object in messages.
Status GetNumber(const json& obj, const std::string& key, const std::string& where, double* out,
                 bool required) {
  auto it = obj.find(key);
  if (it == obj.end()) {
    if (required) return InvalidArgumentError(where + ": missing key '" + key + "'");
    return Status::Ok();
  }
  if (!it->is_number())
    return InvalidArgumentError(where + "." + key + ": expected a number, found " + it->dump());
  *out = it->get<double>();
  if (!std::isfinite(*out)) return InvalidArgumentError(where + "." + key + ": must be finite");
  return Status::Ok();
}

struct Intrinsics {
  double fl_x = 0, fl_y = 0, cx = 0, cy = 0, w = 0, h = 0;
  std::string model = "PINHOLE";
  double d[4] = {0, 0, 0, 0};
};

Status ReadIntrinsics(const json& obj, const std::string& where, bool required, Intrinsics* in) {
  NV_RETURN_IF_ERROR(GetNumber(obj, "fl_x", where, &in->fl_x, required));
  in->fl_y = in->fl_x;
  NV_RETURN_IF_ERROR(GetNumber(obj, "fl_y", where, &in->fl_y, false));
  NV_RETURN_IF_ERROR(GetNumber(obj, "cx", where, &in->cx, required));
  NV_RETURN_IF_ERROR(GetNumber(obj, "cy", where, &in->cy, required));
  NV_RETURN_IF_ERROR(GetNumber(obj, "w", where, &in->w, required));
  NV_RETURN_IF_ERROR(GetNumber(obj, "h", where, &in->h, required));
  if (auto it = obj.find("camera_model"); it != obj.end()) {
    if (!it->is_string()) return InvalidArgumentError(where + ".camera_model: expected a string");
    in->model = it->get<std::string>();
  }
  const bool fisheye = in->model == "OPENCV_FISHEYE";
  const char* keys_radtan[4] = {"k1", "k2", "p1", "p2"};
  const char* keys_fisheye[4] = {"k1", "k2", "k3", "k4"};
  for (int i = 0; i < 4; ++i)
    NV_RETURN_IF_ERROR(
        GetNumber(obj, fisheye ? keys_fisheye[i] : keys_radtan[i], where, &in->d[i], false));
  return Status::Ok();
}

Result<Camera> MakeCamera(const Intrinsics& in, const std::string& where) {
  DistortionModel model;
  if (in.model == "PINHOLE" || in.model == "SIMPLE_PINHOLE") {
    model = DistortionModel::kNone;
  } else if (in.model == "OPENCV") {
    model = DistortionModel::kRadtan;
  } else if (in.model == "OPENCV_FISHEYE") {
    model = DistortionModel::kEquidistant;
  } else {
    return InvalidArgumentError(where + ".camera_model: '" + in.model +
                                "' is not supported (PINHOLE, OPENCV, OPENCV_FISHEYE)");
  }
  if (in.w != std::floor(in.w) || in.h != std::floor(in.h) || in.w < 1 || in.h < 1 ||
      in.w > 16384 || in.h > 16384)
    return InvalidArgumentError(where + ": w and h must be positive integers, got " +
                                std::to_string(in.w) + " x " + std::to_string(in.h));
  auto cam = Camera::Create(static_cast<int>(in.w), static_cast<int>(in.h), in.fl_x, in.fl_y, in.cx,
                            in.cy, model, Vec4(in.d[0], in.d[1], in.d[2], in.d[3]));
  if (!cam.ok()) return cam.status().WithContext(where);
  return cam;
}

Status ReadMatrix4(const json& obj, const std::string& where, Mat4* out) {
  auto it = obj.find("transform_matrix");
  if (it == obj.end()) return InvalidArgumentError(where + ": missing key 'transform_matrix'");
  const json& m = *it;
  if (!m.is_array() || m.size() != 4)
    return InvalidArgumentError(where + ".transform_matrix: expected 4 rows of 4 numbers");
  for (int r = 0; r < 4; ++r) {
    if (!m[r].is_array() || m[r].size() != 4)
      return InvalidArgumentError(where + ".transform_matrix[" + std::to_string(r) +
                                  "]: expected 4 numbers");
    for (int c = 0; c < 4; ++c) {
      if (!m[r][c].is_number())
        return InvalidArgumentError(where + ".transform_matrix[" + std::to_string(r) + "][" +
                                    std::to_string(c) + "]: expected a number");
      (*out)(r, c) = m[r][c].get<double>();
    }
  }
  if (!out->allFinite()) return InvalidArgumentError(where + ".transform_matrix: not finite");
  const Mat3 R = out->block<3, 3>(0, 0);
  if ((R.transpose() * R - Mat3::Identity()).norm() > 1e-3 || R.determinant() < 0.0)
    return InvalidArgumentError(
        where +
        ".transform_matrix: the rotation block is not a rotation (scaled or "
        "reflected matrices are not supported)");
  return Status::Ok();
}

}  // namespace

Result<KeyframeSet> LoadKeyframes(const std::string& map_dir, bool load_images) {
  const fs::path path = fs::path(map_dir) / "transforms.json";
  const std::string name = path.string();
  std::ifstream in(path);
  if (!in) return NotFoundError(name + ": cannot open (is '" + map_dir + "' a map folder?)");
  json root;
  try {
    in >> root;
  } catch (const json::exception& e) {
    return InvalidArgumentError(name + ": invalid JSON: " + e.what());
  }
  if (!root.is_object())
    return InvalidArgumentError(name + ": expected a JSON object at the top level");

  KeyframeSet set;
  set.map_dir = map_dir;
  Intrinsics top;
  const bool top_has_intrinsics = root.contains("fl_x");
  NV_RETURN_IF_ERROR(ReadIntrinsics(root, name, top_has_intrinsics, &top));

  if (auto it = root.find("nerfvins_scene_bounds"); it != root.end()) {
    const json& b = *it;
    auto read3 = [&](const char* key, Vec3* v) -> Status {
      if (!b.is_object() || !b.contains(key) || !b[key].is_array() || b[key].size() != 3)
        return InvalidArgumentError(name + ": nerfvins_scene_bounds." + key +
                                    ": expected 3 numbers");
      for (int i = 0; i < 3; ++i) {
        if (!b[key][i].is_number())
          return InvalidArgumentError(name + ": nerfvins_scene_bounds." + key +
                                      ": expected 3 numbers");
        (*v)[i] = b[key][i].get<double>();
      }
      return Status::Ok();
    };
    NV_RETURN_IF_ERROR(read3("min", &set.scene_bounds_min));
    NV_RETURN_IF_ERROR(read3("max", &set.scene_bounds_max));
    if (!((set.scene_bounds_max - set.scene_bounds_min).minCoeff() > 0.0))
      return InvalidArgumentError(name +
                                  ": nerfvins_scene_bounds: max must exceed min on every axis");
    set.has_scene_bounds = true;
  }

  auto frames = root.find("frames");
  if (frames == root.end() || !frames->is_array())
    return InvalidArgumentError(name + ": missing key 'frames' (a list)");
  if (frames->empty()) return InvalidArgumentError(name + ": 'frames' is empty");
  for (size_t i = 0; i < frames->size(); ++i) {
    const json& f = (*frames)[i];
    const std::string where = name + ": frames[" + std::to_string(i) + "]";
    if (!f.is_object()) return InvalidArgumentError(where + ": expected an object");
    Keyframe kf;
    kf.index = static_cast<int>(i);
    auto fp = f.find("file_path");
    if (fp == f.end() || !fp->is_string())
      return InvalidArgumentError(where + ": missing key 'file_path' (a string)");
    kf.file_path = fp->get<std::string>();
    if (auto ts = f.find("timestamp_ns"); ts != f.end() && ts->is_number_integer())
      kf.timestamp_ns = ts->get<int64_t>();
    Mat4 T;
    NV_RETURN_IF_ERROR(ReadMatrix4(f, where, &T));
    kf.T_map_cam = SE3d(Mat4(T * GlToCv()));
    Intrinsics intr = top;
    NV_RETURN_IF_ERROR(ReadIntrinsics(f, where, !top_has_intrinsics, &intr));
    NV_ASSIGN_OR_RETURN(kf.camera, MakeCamera(intr, top_has_intrinsics ? name : where));
    if (load_images) {
      fs::path img_path = fs::path(kf.file_path);
      if (img_path.is_relative()) img_path = fs::path(map_dir) / img_path;
      std::error_code ec;
      if (!fs::exists(img_path, ec))
        return NotFoundError(where + ".file_path: image '" + img_path.string() +
                             "' does not exist");
      cv::Mat bgr = cv::imread(img_path.string(), cv::IMREAD_COLOR);
      if (bgr.empty())
        return InvalidArgumentError(where + ".file_path: cannot decode image '" +
                                    img_path.string() + "'");
      if (bgr.cols != kf.camera.width() || bgr.rows != kf.camera.height())
        return InvalidArgumentError(where + ".file_path: image '" + img_path.string() + "' is " +
                                    std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) +
                                    " but the camera is " + std::to_string(kf.camera.width()) +
                                    "x" + std::to_string(kf.camera.height()));
      cv::cvtColor(bgr, kf.rgb, cv::COLOR_BGR2RGB);
    }
    set.frames.push_back(std::move(kf));
  }
  return set;
}

Status WriteTransformsJson(const std::string& path, const std::vector<Keyframe>& frames,
                           const Vec3* bmin, const Vec3* bmax) {
  if (frames.empty()) return InvalidArgumentError("WriteTransformsJson: no frames");
  const Camera& c = frames[0].camera;
  json root;
  const bool fisheye = c.model() == DistortionModel::kEquidistant;
  root["camera_model"] = c.model() == DistortionModel::kNone ? "PINHOLE"
                         : fisheye                           ? "OPENCV_FISHEYE"
                                                             : "OPENCV";
  root["fl_x"] = c.fx();
  root["fl_y"] = c.fy();
  root["cx"] = c.cx();
  root["cy"] = c.cy();
  root["w"] = c.width();
  root["h"] = c.height();
  const char* keys_radtan[4] = {"k1", "k2", "p1", "p2"};
  const char* keys_fisheye[4] = {"k1", "k2", "k3", "k4"};
  for (int i = 0; i < 4; ++i) root[fisheye ? keys_fisheye[i] : keys_radtan[i]] = c.distortion()[i];
  if (bmin && bmax) {
    root["nerfvins_scene_bounds"] = {{"min", {bmin->x(), bmin->y(), bmin->z()}},
                                     {"max", {bmax->x(), bmax->y(), bmax->z()}}};
  }
  json list = json::array();
  for (size_t i = 0; i < frames.size(); ++i) {
    const Mat4 T = frames[i].T_map_cam.matrix() * GlToCv();
    json m = json::array();
    for (int r = 0; r < 4; ++r) m.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
    json f = {{"file_path", frames[i].file_path},
              {"transform_matrix", m},
              {"index", static_cast<int>(i)},
              {"timestamp_ns", frames[i].timestamp_ns}};
    list.push_back(f);
  }
  root["frames"] = list;
  std::ofstream out(path);
  if (!out) return InternalError("cannot write '" + path + "'");
  out << root.dump(2) << "\n";
  if (!out) return InternalError("error writing '" + path + "'");
  return Status::Ok();
}

bool BearingTable::Matches(const Camera& c) const {
  return !xyz.empty() && c.width() == camera.width() && c.height() == camera.height() &&
         c.model() == camera.model() && c.params() == camera.params();
}

BearingTable ComputeBearings(const Camera& camera) {
  BearingTable t;
  t.camera = camera;
  const int w = camera.width(), h = camera.height();
  t.xyz.resize(static_cast<size_t>(w) * h * 3);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      Vec3 b;
      float* o = t.xyz.data() + 3 * (static_cast<size_t>(v) * w + u);
      if (camera.Unproject(Vec2(u, v), &b) && b.allFinite()) {
        o[0] = static_cast<float>(b.x());
        o[1] = static_cast<float>(b.y());
        o[2] = static_cast<float>(b.z());
      } else {
        o[0] = o[1] = o[2] = std::numeric_limits<float>::quiet_NaN();
      }
    }
  return t;
}

}  // namespace nerfvins::nerf
