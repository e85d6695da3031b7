// transforms.json of a map folder: WriteTransformsJson, ReadTransformsJson
// (nerfvins/sdk/map_folder.h).
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "nerfvins/sdk/map_folder.h"

namespace nerfvins::map {

using json = nlohmann::json;

namespace {

/// Largest image side transforms.json may give (the plugin SDK's kMaxImageSide).
constexpr double kMaxSide = 16384;

const Mat4& GlFlip() {
  static const Mat4 flip = Vec4(1.0, -1.0, -1.0, 1.0).asDiagonal();
  return flip;
}

/// Messages read "<file>: <key path>: <problem>".
class Where {
 public:
  explicit Where(std::string file) : file_(std::move(file)) {}
  const std::string& file() const { return file_; }
  Status Invalid(const std::string& key_path, const std::string& problem) const {
    return InvalidArgumentError(file_ + ": " + key_path + ": " + problem);
  }

 private:
  std::string file_;
};

/// "fl_x" at the top level, "frames[3].fl_x" in a frame.
std::string KeyPath(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

/// The intrinsics keys of one JSON object (the top level or a frame).
struct IntrinsicKeys {
  std::optional<double> w, h, fl_x, fl_y, cx, cy;
  std::optional<double> k1, k2, k3, k4, p1, p2;
  std::optional<std::string> camera_model;
  bool any() const {
    return w || h || fl_x || fl_y || cx || cy || k1 || k2 || k3 || k4 || p1 || p2 || camera_model;
  }
};

Status ReadNumber(const json& obj, const char* key, const std::string& prefix, const Where& where,
                  std::optional<double>* out) {
  const auto it = obj.find(key);
  if (it == obj.end()) return Status::Ok();
  if (!it->is_number())
    return where.Invalid(KeyPath(prefix, key), "expected a number, found " + it->dump());
  const double v = it->get<double>();
  if (!std::isfinite(v)) return where.Invalid(KeyPath(prefix, key), "must be finite");
  *out = v;
  return Status::Ok();
}

Status ReadIntrinsicKeys(const json& obj, const std::string& prefix, const Where& where,
                         IntrinsicKeys* k) {
  struct Field {
    const char* key;
    std::optional<double>* value;
  };
  for (const Field& f :
       {Field{"w", &k->w}, Field{"h", &k->h}, Field{"fl_x", &k->fl_x}, Field{"fl_y", &k->fl_y},
        Field{"cx", &k->cx}, Field{"cy", &k->cy}, Field{"k1", &k->k1}, Field{"k2", &k->k2},
        Field{"k3", &k->k3}, Field{"k4", &k->k4}, Field{"p1", &k->p1}, Field{"p2", &k->p2}})
    NV_RETURN_IF_ERROR(ReadNumber(obj, f.key, prefix, where, f.value));
  if (const auto it = obj.find("camera_model"); it != obj.end()) {
    if (!it->is_string())
      return where.Invalid(KeyPath(prefix, "camera_model"),
                           "expected a string, found " + it->dump());
    k->camera_model = it->get<std::string>();
  }
  return Status::Ok();
}

/// The camera of `own` over `top` (own may be NULL). `prefix` names the
/// object whose camera this is ("" top level, "frames[3]").
Result<Camera> MakeCamera(const IntrinsicKeys& top, const IntrinsicKeys* own,
                          const std::string& prefix, const Where& where) {
  auto pick = [&](std::optional<double> IntrinsicKeys::*field) {
    return own != nullptr && (own->*field) ? own->*field : top.*field;
  };
  const std::optional<double> w = pick(&IntrinsicKeys::w), h = pick(&IntrinsicKeys::h),
                              fl_x = pick(&IntrinsicKeys::fl_x);
  const std::string camera = prefix.empty() ? std::string("camera") : prefix;
  if (!w || !h || !fl_x)
    return where.Invalid(camera, std::string("missing ") +
                                     (!w   ? "w"
                                      : !h ? "h"
                                           : "fl_x") +
                                     " (the camera needs w, h and fl_x, at the top level or "
                                     "per frame)");
  if (*w != std::floor(*w) || *h != std::floor(*h) || *w < 1 || *h < 1 || *w > kMaxSide ||
      *h > kMaxSide) {
    std::ostringstream os;
    os << "w and h must be integers in [1, 16384], got " << *w << " x " << *h;
    return where.Invalid(camera, os.str());
  }
  std::string model_name;
  if (own != nullptr && own->camera_model) {
    model_name = *own->camera_model;
  } else if (top.camera_model) {
    model_name = *top.camera_model;
  } else {
    // No camera_model: distortion coefficients mean OpenCV radtan.
    model_name = pick(&IntrinsicKeys::k1) ? "OPENCV" : "PINHOLE";
  }
  using Key = std::optional<double> IntrinsicKeys::*;
  static constexpr Key kRadtanKeys[4] = {&IntrinsicKeys::k1, &IntrinsicKeys::k2, &IntrinsicKeys::p1,
                                         &IntrinsicKeys::p2};
  static constexpr Key kFisheyeKeys[4] = {&IntrinsicKeys::k1, &IntrinsicKeys::k2,
                                          &IntrinsicKeys::k3, &IntrinsicKeys::k4};
  DistortionModel model = DistortionModel::kNone;
  const Key* keys = nullptr;  // the model's 4 coefficients, none for a pinhole
  if (model_name == "OPENCV") {
    model = DistortionModel::kRadtan;
    keys = kRadtanKeys;
  } else if (model_name == "OPENCV_FISHEYE") {
    model = DistortionModel::kEquidistant;
    keys = kFisheyeKeys;
  } else if (model_name != "PINHOLE" && model_name != "SIMPLE_PINHOLE") {
    return where.Invalid(KeyPath(prefix, "camera_model"),
                         "'" + model_name +
                             "' is not supported (OPENCV, OPENCV_FISHEYE, PINHOLE, "
                             "SIMPLE_PINHOLE)");
  }
  Vec4 d = Vec4::Zero();
  for (int i = 0; keys != nullptr && i < 4; ++i)
    if (const std::optional<double> v = pick(keys[i])) d[i] = *v;
  const int wi = static_cast<int>(*w), hi = static_cast<int>(*h);
  const std::optional<double> fl_y = pick(&IntrinsicKeys::fl_y), cx = pick(&IntrinsicKeys::cx),
                              cy = pick(&IntrinsicKeys::cy);
  Result<Camera> cam =
      Camera::Create(wi, hi, *fl_x, fl_y ? *fl_y : *fl_x, cx ? *cx : 0.5 * (wi - 1),
                     cy ? *cy : 0.5 * (hi - 1), model, d);
  // Camera::Create names the field ("camera.fx must be finite and > 0, got -3").
  if (!cam.ok())
    return cam.status().WithContext(prefix.empty() ? where.file() : where.file() + ": " + prefix);
  return cam;
}

Result<Mat4> ReadMatrix(const json& node, const std::string& key_path, const Where& where) {
  if (!node.is_array() || node.size() != 4)
    return where.Invalid(key_path, "expected 4 rows of 4 numbers");
  Mat4 M;
  for (int r = 0; r < 4; ++r) {
    const json& row = node[r];
    const std::string row_path = key_path + "[" + std::to_string(r) + "]";
    if (!row.is_array() || row.size() != 4) return where.Invalid(row_path, "expected 4 numbers");
    for (int c = 0; c < 4; ++c) {
      if (!row[c].is_number())
        return where.Invalid(row_path + "[" + std::to_string(c) + "]", "expected a number");
      M(r, c) = row[c].get<double>();
    }
  }
  return M;
}

Result<Vec3> ReadVec3(const json& obj, const char* key, const std::string& prefix,
                      const Where& where) {
  const std::string path = KeyPath(prefix, key);
  const auto it = obj.find(key);
  if (it == obj.end() || !it->is_array() || it->size() != 3)
    return where.Invalid(path, "expected a list of 3 numbers");
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[i].is_number()) return where.Invalid(path, "expected a list of 3 numbers");
    v[i] = (*it)[i].get<double>();
  }
  if (!v.allFinite()) return where.Invalid(path, "must be finite");
  return v;
}

/// The intrinsics keys of `c` into `obj`.
void WriteIntrinsics(const Camera& c, json* obj) {
  json& o = *obj;
  o["camera_model"] = CameraModelName(c.model());
  o["fl_x"] = c.fx();
  o["fl_y"] = c.fy();
  o["cx"] = c.cx();
  o["cy"] = c.cy();
  o["w"] = c.width();
  o["h"] = c.height();
  const Vec4 d = c.distortion();
  if (c.model() == DistortionModel::kRadtan) {
    o["k1"] = d[0];
    o["k2"] = d[1];
    o["p1"] = d[2];
    o["p2"] = d[3];
  } else if (c.model() == DistortionModel::kEquidistant) {
    o["k1"] = d[0];
    o["k2"] = d[1];
    o["k3"] = d[2];
    o["k4"] = d[3];
  }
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
  const double det = R.determinant();
  if (ortho > 1e-6 || std::abs(det - 1.0) > 1e-6) {
    std::ostringstream os;
    os << "transform_matrix: the rotation block is not orthonormal with det +1 (max |R^T R - I| = "
       << ortho << ", det " << det << "; scaled or mirrored matrices are not supported)";
    return InvalidArgumentError(os.str());
  }
  // The rotation block is re-orthonormalized through its quaternion.
  return SE3d(T);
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
  json root;
  WriteIntrinsics(t.camera, &root);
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
    json frame = {{"file_path", f.file_path},
                  {"transform_matrix", rows},
                  {"timestamp_ns", f.timestamp_ns},
                  {"index", f.index}};
    if (f.camera) WriteIntrinsics(*f.camera, &frame);
    frames.push_back(std::move(frame));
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
  const Where where(path);
  std::ifstream in(path);
  if (!in)
    return NotFoundError(path +
                         ": cannot open (a map folder holds map.yaml, transforms.json and "
                         "images/, see docs/MAP_FORMAT.md)");
  json root;
  try {
    root = json::parse(in);
  } catch (const json::exception& e) {
    return InvalidArgumentError(path + ": invalid JSON: " + e.what());
  }
  if (!root.is_object()) return InvalidArgumentError(path + ": the root must be a JSON object");

  TransformsJson t;
  IntrinsicKeys top;
  NV_RETURN_IF_ERROR(ReadIntrinsicKeys(root, "", where, &top));
  // A complete top-level camera (else every frame completes its own).
  const bool top_has_camera = top.w && top.h && top.fl_x;

  if (const auto b = root.find("nerfvins_scene_bounds"); b != root.end()) {
    if (!b->is_object())
      return where.Invalid("nerfvins_scene_bounds",
                           "expected {\"min\": [x, y, z], \"max\": [...]}");
    SceneBounds sb;
    NV_ASSIGN_OR_RETURN(sb.min, ReadVec3(*b, "min", "nerfvins_scene_bounds", where));
    NV_ASSIGN_OR_RETURN(sb.max, ReadVec3(*b, "max", "nerfvins_scene_bounds", where));
    if ((sb.max - sb.min).minCoeff() < 0.0)
      return where.Invalid("nerfvins_scene_bounds", "max must not be below min on any axis");
    t.bounds = sb;
  }

  const auto frames = root.find("frames");
  if (frames == root.end() || !frames->is_array())
    return where.Invalid("frames", "missing (a list of the keyframes)");
  if (frames->empty()) return where.Invalid("frames", "empty (a map has at least one keyframe)");
  if (top_has_camera) {
    NV_ASSIGN_OR_RETURN(t.camera, MakeCamera(top, nullptr, "", where));
  }
  for (size_t i = 0; i < frames->size(); ++i) {
    const std::string prefix = "frames[" + std::to_string(i) + "]";
    const json& f = (*frames)[i];
    if (!f.is_object()) return where.Invalid(prefix, "expected an object");
    MapFrame mf;
    mf.index = static_cast<int>(i);
    if (const auto it = f.find("index"); it != f.end()) {
      if (!it->is_number_integer())
        return where.Invalid(prefix + ".index", "expected an integer, found " + it->dump());
      mf.index = it->get<int>();
    }
    const auto fp = f.find("file_path");
    if (fp == f.end() || !fp->is_string())
      return where.Invalid(prefix + ".file_path",
                           "missing (a string: the image, relative to "
                           "the map folder)");
    mf.file_path = fp->get<std::string>();
    if (const auto ts = f.find("timestamp_ns"); ts != f.end()) {
      if (!ts->is_number_integer())
        return where.Invalid(prefix + ".timestamp_ns", "expected an integer, found " + ts->dump());
      mf.timestamp_ns = ts->get<int64_t>();
    }
    const auto tm = f.find("transform_matrix");
    if (tm == f.end()) return where.Invalid(prefix + ".transform_matrix", "missing");
    NV_ASSIGN_OR_RETURN(const Mat4 M, ReadMatrix(*tm, prefix + ".transform_matrix", where));
    Result<SE3d> T = PoseFromGlMatrix(M);
    if (!T.ok()) return T.status().WithContext(path + ": " + prefix);
    mf.T_map_cam = *T;
    IntrinsicKeys own;
    NV_RETURN_IF_ERROR(ReadIntrinsicKeys(f, prefix, where, &own));
    if (own.any() || !top_has_camera) {
      NV_ASSIGN_OR_RETURN(Camera c, MakeCamera(top, &own, prefix, where));
      mf.camera = c;
      if (!top_has_camera && i == 0) t.camera = c;
    }
    t.frames.push_back(std::move(mf));
  }
  return t;
}

}  // namespace nerfvins::map
