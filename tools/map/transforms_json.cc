#include "tools/map/transforms_json.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

namespace nerfvins::map {

using json = nlohmann::json;

namespace {

const Mat4& GlFlip() {
  static const Mat4 flip = Vec4(1.0, -1.0, -1.0, 1.0).asDiagonal();
  return flip;
}

Result<double> GetNumber(const json& obj, const std::string& key, const std::string& file) {
  if (!obj.contains(key)) return InvalidArgumentError(file + ": '" + key + "' is missing");
  if (!obj[key].is_number())
    return InvalidArgumentError(file + ": '" + key + "' must be a number, found " +
                                obj[key].dump());
  return obj[key].get<double>();
}

}  // namespace

Mat4 GlMatrixFromPose(const SE3d& T_map_cam) { return T_map_cam.matrix() * GlFlip(); }

Result<SE3d> PoseFromGlMatrix(const Mat4& M) {
  if (!M.allFinite()) return InvalidArgumentError("transform_matrix is not finite");
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    return InvalidArgumentError("transform_matrix: the last row must be (0, 0, 0, 1)");
  const Mat4 T = M * GlFlip();
  const Mat3 R = T.block<3, 3>(0, 0);
  const double ortho = (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff();
  if (ortho > 1e-6 || std::abs(R.determinant() - 1.0) > 1e-6)
    return InvalidArgumentError(
        "transform_matrix: the rotation block is not orthonormal with det +1");
  return SE3d(Quat(R).normalized(), Vec3(T.block<3, 1>(0, 3)));
}

const char* CameraModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kRadtan:
      return "OPENCV";
    case DistortionModel::kEquidistant:
      return "OPENCV_FISHEYE";
    case DistortionModel::kNone:
      return "PINHOLE";
  }
  return "PINHOLE";
}

Status WriteTransformsJson(const std::string& path, const TransformsJson& t) {
  const Camera& c = t.camera;
  json root;
  root["camera_model"] = CameraModelName(c.model());
  root["fl_x"] = c.fx();
  root["fl_y"] = c.fy();
  root["cx"] = c.cx();
  root["cy"] = c.cy();
  root["w"] = c.width();
  root["h"] = c.height();
  const Vec4 d = c.distortion();
  if (c.model() == DistortionModel::kRadtan) {
    root["k1"] = d[0];
    root["k2"] = d[1];
    root["p1"] = d[2];
    root["p2"] = d[3];
  } else if (c.model() == DistortionModel::kEquidistant) {
    root["k1"] = d[0];
    root["k2"] = d[1];
    root["k3"] = d[2];
    root["k4"] = d[3];
  }
  if (t.bounds) {
    root["nerfvins_scene_bounds"] = {
        {"min", {t.bounds->min.x(), t.bounds->min.y(), t.bounds->min.z()}},
        {"max", {t.bounds->max.x(), t.bounds->max.y(), t.bounds->max.z()}}};
  }
  json frames = json::array();
  for (const MapFrame& f : t.frames) {
    const Mat4 M = GlMatrixFromPose(f.T_map_cam);
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
    frames.push_back({{"file_path", f.file_path},
                      {"transform_matrix", rows},
                      {"timestamp_ns", f.timestamp_ns},
                      {"index", f.index}});
  }
  root["frames"] = frames;
  std::ofstream out(path);
  if (!out) return InternalError("cannot write '" + path + "'");
  // nlohmann writes doubles with the shortest representation that round-trips.
  out << root.dump(2) << "\n";
  if (!out) return InternalError("write error on '" + path + "'");
  return Status::Ok();
}

Result<TransformsJson> ReadTransformsJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("'" + path + "' not found");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    return InvalidArgumentError("'" + path + "' is not valid JSON: " + e.what());
  }
  if (!root.is_object()) return InvalidArgumentError(path + ": the root must be an object");
  TransformsJson t;
  try {
    NV_ASSIGN_OR_RETURN(const double w, GetNumber(root, "w", path));
    NV_ASSIGN_OR_RETURN(const double h, GetNumber(root, "h", path));
    NV_ASSIGN_OR_RETURN(const double fx, GetNumber(root, "fl_x", path));
    const double fy = root.contains("fl_y") ? root["fl_y"].get<double>() : fx;
    const double cx = root.contains("cx") ? root["cx"].get<double>() : 0.5 * (w - 1);
    const double cy = root.contains("cy") ? root["cy"].get<double>() : 0.5 * (h - 1);
    const std::string model = root.value("camera_model", std::string("PINHOLE"));
    DistortionModel dm = DistortionModel::kNone;
    std::vector<const char*> keys;
    if (model == "OPENCV") {
      dm = DistortionModel::kRadtan;
      keys = {"k1", "k2", "p1", "p2"};
    } else if (model == "OPENCV_FISHEYE") {
      dm = DistortionModel::kEquidistant;
      keys = {"k1", "k2", "k3", "k4"};
    } else if (model != "PINHOLE") {
      return InvalidArgumentError(path + ": camera_model '" + model +
                                  "' is not supported (OPENCV, OPENCV_FISHEYE, PINHOLE)");
    }
    Vec4 d = Vec4::Zero();
    for (size_t i = 0; i < keys.size(); ++i)
      if (root.contains(keys[i])) d[static_cast<int>(i)] = root[keys[i]].get<double>();
    Result<Camera> cam =
        Camera::Create(static_cast<int>(w), static_cast<int>(h), fx, fy, cx, cy, dm, d);
    if (!cam.ok()) return cam.status().WithContext(path);
    t.camera = *cam;
    if (root.contains("nerfvins_scene_bounds")) {
      const json& b = root["nerfvins_scene_bounds"];
      SceneBounds sb;
      for (int i = 0; i < 3; ++i) {
        sb.min[i] = b.at("min").at(i).get<double>();
        sb.max[i] = b.at("max").at(i).get<double>();
      }
      t.bounds = sb;
    }
    if (!root.contains("frames") || !root["frames"].is_array())
      return InvalidArgumentError(path + ": 'frames' (a list) is missing");
    const json& frames = root["frames"];
    for (size_t i = 0; i < frames.size(); ++i) {
      const std::string where = path + ": frames[" + std::to_string(i) + "]";
      const json& f = frames[i];
      MapFrame mf;
      mf.index = f.value("index", static_cast<int>(i));
      mf.file_path = f.at("file_path").get<std::string>();
      mf.timestamp_ns = f.value("timestamp_ns", int64_t{0});
      const json& m = f.at("transform_matrix");
      if (!m.is_array() || m.size() != 4)
        return InvalidArgumentError(where + ".transform_matrix: expected 4 rows of 4 numbers");
      Mat4 M;
      for (int r = 0; r < 4; ++r) {
        if (!m[r].is_array() || m[r].size() != 4)
          return InvalidArgumentError(where + ".transform_matrix[" + std::to_string(r) +
                                      "]: expected 4 numbers");
        for (int c = 0; c < 4; ++c) M(r, c) = m[r][c].get<double>();
      }
      Result<SE3d> T = PoseFromGlMatrix(M);
      if (!T.ok()) return T.status().WithContext(where);
      mf.T_map_cam = *T;
      t.frames.push_back(std::move(mf));
    }
  } catch (const json::exception& e) {
    return InvalidArgumentError(path + ": " + e.what());
  }
  return t;
}

}  // namespace nerfvins::map
