// Kalibr camchain / IMU YAML readers and writers (server/sensor/io.h).
//
// Accepted layouts:
//  * raw Kalibr output (camchain-imucam.yaml, imu-*.yaml): camN maps with
//    T_cam_imu (4x4, maps imu to cam coordinates) and timeshift_cam_imu;
//  * the OpenVINS layout of the same data: a leading "%YAML:1.0" directive
//    (OpenCV FileStorage style) and, in some files, T_imu_cam instead of
//    T_cam_imu (the EuRoC kalibr_imucam_chain.yaml of open_vins).
// Keys these third-party files carry beyond the ones read here are ignored.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <map>
#include <sstream>

#include "server/sensor/io.h"
#include "server/sensor/text_io.h"

namespace nerfvins {

using sensor_internal::Format;
using sensor_internal::ReadFileText;
using sensor_internal::Where;
using sensor_internal::WriteFileText;

namespace {

// Max |R^T R - I| (Frobenius) of a rotation block that is re-orthonormalized;
// anything worse is not a rotation that lost digits but a wrong matrix.
constexpr double kMaxRotationDefect = 1e-3;

// yaml-cpp wants "%YAML 1.0"; OpenCV FileStorage (and so OpenVINS) writes
// "%YAML:1.0". The directive line is blanked (not removed) so the line numbers
// in error messages stay those of the file.
std::string DropOpenCvYamlDirective(std::string text) {
  size_t pos = 0;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    if (text.compare(pos, 6, "%YAML:") == 0) {
      for (size_t i = pos; i < end; ++i)
        if (text[i] != '\r') text[i] = ' ';
    }
    pos = end + 1;
  }
  return text;
}

std::string NodeText(const YAML::Node& n) {
  if (!n.IsDefined()) return "nothing";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list of " + std::to_string(n.size());
  if (n.IsMap()) return "a mapping";
  return "null";
}

// Reads fields of a YAML map with errors "<file>:<line>: <key.path>: <what>".
class YamlFields {
 public:
  /// `line` is the line of this map's own key (errors about missing keys
  /// point there); 0 for the document root.
  YamlFields(std::string file, YAML::Node node, std::string path, int line)
      : file_(std::move(file)), node_(std::move(node)), path_(std::move(path)), line_(line) {
    if (node_.IsMap()) {
      for (const auto& kv : node_) key_lines_[kv.first.Scalar()] = LineOf(kv.first);
    }
  }

  const YAML::Node& node() const { return node_; }
  std::string KeyPath(const std::string& key) const {
    return path_.empty() ? key : path_ + "." + key;
  }

  /// "<file>:<line>: <key.path>: <what>" at the key's node (or at this map
  /// when the key is absent).
  Status Error(const std::string& key, const std::string& what) const {
    const auto it = key_lines_.find(key);
    const int line = it != key_lines_.end() ? it->second : line_;
    return InvalidArgumentError(Where(file_, line) + ": " + KeyPath(key) + ": " + what);
  }

  bool Has(const std::string& key) const { return Get(key).IsDefined(); }

  Status Double(const std::string& key, double* out) const {
    const YAML::Node n = Get(key);
    if (!n.IsDefined()) return Error(key, "missing key");
    return ToDouble(n, key, out);
  }

  Status String(const std::string& key, std::string* out) const {
    const YAML::Node n = Get(key);
    if (!n.IsDefined()) return Error(key, "missing key");
    if (!n.IsScalar()) return Error(key, "expected a string, got " + NodeText(n));
    *out = n.Scalar();
    return Status::Ok();
  }

  /// A flat list of exactly `count` numbers (count < 0: any length).
  Status DoubleList(const std::string& key, int count, std::vector<double>* out) const {
    const YAML::Node n = Get(key);
    if (!n.IsDefined()) return Error(key, "missing key");
    if (!n.IsSequence()) return Error(key, "expected a list of numbers, got " + NodeText(n));
    if (count >= 0 && static_cast<int>(n.size()) != count)
      return Error(
          key, "expected " + std::to_string(count) + " numbers, got " + std::to_string(n.size()));
    out->clear();
    for (size_t i = 0; i < n.size(); ++i) {
      double v = 0.0;
      NV_RETURN_IF_ERROR(ToDouble(n[i], key + "[" + std::to_string(i) + "]", &v));
      out->push_back(v);
    }
    return Status::Ok();
  }

  Status IntList(const std::string& key, int count, std::vector<int>* out) const {
    const YAML::Node n = Get(key);
    if (!n.IsDefined()) return Error(key, "missing key");
    if (!n.IsSequence()) return Error(key, "expected a list of integers, got " + NodeText(n));
    if (static_cast<int>(n.size()) != count)
      return Error(
          key, "expected " + std::to_string(count) + " integers, got " + std::to_string(n.size()));
    out->clear();
    for (size_t i = 0; i < n.size(); ++i) {
      const std::string sub = key + "[" + std::to_string(i) + "]";
      int v = 0;
      if (!n[i].IsScalar()) return ErrorAt(n[i], sub, "expected an integer, got " + NodeText(n[i]));
      try {
        v = n[i].as<int>();
      } catch (const YAML::Exception&) {
        return ErrorAt(n[i], sub, "expected an integer, got " + NodeText(n[i]));
      }
      out->push_back(v);
    }
    return Status::Ok();
  }

  /// A 4x4 matrix as 4 rows of 4 numbers (Kalibr) or 16 numbers row-major.
  Status Matrix4(const std::string& key, Mat4* out) const {
    const YAML::Node n = Get(key);
    if (!n.IsDefined()) return Error(key, "missing key");
    if (!n.IsSequence()) return Error(key, "expected 4 rows of 4 numbers, got " + NodeText(n));
    if (n.size() == 16 && !n[0].IsSequence()) {
      for (int i = 0; i < 16; ++i)
        NV_RETURN_IF_ERROR(
            ToDouble(n[i], key + "[" + std::to_string(i) + "]", &(*out)(i / 4, i % 4)));
      return Status::Ok();
    }
    if (n.size() != 4) return Error(key, "expected 4 rows of 4 numbers, got " + NodeText(n));
    for (int r = 0; r < 4; ++r) {
      const YAML::Node row = n[r];
      const std::string rk = key + "[" + std::to_string(r) + "]";
      if (!row.IsSequence() || row.size() != 4)
        return ErrorAt(row, rk, "expected a row of 4 numbers, got " + NodeText(row));
      for (int c = 0; c < 4; ++c)
        NV_RETURN_IF_ERROR(ToDouble(row[c], rk + "[" + std::to_string(c) + "]", &(*out)(r, c)));
    }
    return Status::Ok();
  }

 private:
  YAML::Node Get(const std::string& key) const {
    if (!node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& cn = node_;
    return cn[key];
  }

  static int LineOf(const YAML::Node& n) {
    if (!n.IsDefined()) return 0;
    const int line = n.Mark().line;
    return line >= 0 ? line + 1 : 0;
  }

  // An error about an element of a list (its own line when it has one).
  Status ErrorAt(const YAML::Node& n, const std::string& key, const std::string& what) const {
    int line = LineOf(n);
    if (line <= 0) {
      const auto it = key_lines_.find(key.substr(0, key.find('[')));
      line = it != key_lines_.end() ? it->second : line_;
    }
    return InvalidArgumentError(Where(file_, line) + ": " + KeyPath(key) + ": " + what);
  }

  Status ToDouble(const YAML::Node& n, const std::string& key, double* out) const {
    if (!n.IsScalar()) return ErrorAt(n, key, "expected a number, got " + NodeText(n));
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      return ErrorAt(n, key, "expected a number, got " + NodeText(n));
    }
    if (!std::isfinite(v)) return ErrorAt(n, key, "must be finite, got " + NodeText(n));
    *out = v;
    return Status::Ok();
  }

  std::string file_;
  YAML::Node node_;
  std::string path_;
  int line_ = 0;
  std::map<std::string, int> key_lines_;
};

// Line (1-based) of the key `key` of a map, 0 if absent.
int KeyLine(const YAML::Node& map, const std::string& key) {
  for (const auto& kv : map) {
    if (kv.first.Scalar() == key) {
      const int line = kv.first.Mark().line;
      return line >= 0 ? line + 1 : 0;
    }
  }
  return 0;
}

Result<YAML::Node> LoadYamlFile(const std::string& path) {
  NV_ASSIGN_OR_RETURN(std::string text, ReadFileText(path));
  text = DropOpenCvYamlDirective(std::move(text));
  Result<YAML::Node> parsed = [&]() -> Result<YAML::Node> {
    try {
      return YAML::Load(text);
    } catch (const YAML::Exception& e) {
      return InvalidArgumentError(Where(path, e.mark.line >= 0 ? e.mark.line + 1 : 0) +
                                  ": YAML parse error: " + e.msg);
    }
  }();
  if (!parsed.ok()) return parsed.status();
  const YAML::Node root = *parsed;
  if (!root.IsDefined() || root.IsNull()) return InvalidArgumentError(path + ": file is empty");
  if (!root.IsMap())
    return InvalidArgumentError(path + ": expected a YAML mapping at the top level, got " +
                                NodeText(root));
  return root;
}

std::string Keys(const YAML::Node& map) {
  std::string out;
  for (const auto& kv : map) {
    if (!out.empty()) out += ", ";
    out += kv.first.Scalar();
  }
  return out.empty() ? "none" : out;
}

// A rigid transform from a 4x4 matrix: last row [0 0 0 1], rotation block
// orthonormal up to kMaxRotationDefect (then re-orthonormalized), det > 0.
Result<SE3d> RigidFromMatrix(const Mat4& T, const YamlFields& f, const std::string& key) {
  if ((T.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9)
    return f.Error(key, "last row must be [0, 0, 0, 1]");
  const Mat3 R = T.block<3, 3>(0, 0);
  const double defect = (R.transpose() * R - Mat3::Identity()).norm();
  if (defect > kMaxRotationDefect || R.determinant() <= 0.0) {
    return f.Error(key, Format("rotation block is not a rotation (|R^T R - I| = %.3g, det = %.6g)",
                               defect, R.determinant()));
  }
  return SE3d(NearestRotation(R), Vec3(T.block<3, 1>(0, 3)));
}

std::string PlainOrQuoted(const std::string& s) {
  bool plain = !s.empty() && s[0] != '-';
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '/' || c == '.' || c == '-';
    plain = plain && ok;
  }
  if (plain) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    if (c == '\n') {
      q += "\\n";
      continue;
    }
    q += c;
  }
  return q + "\"";
}

std::string G17(double v) { return Format("%.17g", v); }

Result<CameraCalibration> ReadKalibrCamchainImpl(const std::string& path,
                                                 const std::string& cam_name) {
  NV_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  const YAML::Node cam_node = root[cam_name];
  if (!cam_node.IsDefined()) {
    return InvalidArgumentError(path + ": " + cam_name +
                                ": missing camera (top-level keys: " + Keys(root) + ")");
  }
  const int cam_line = KeyLine(root, cam_name);
  if (!cam_node.IsMap()) {
    return InvalidArgumentError(Where(path, cam_line) + ": " + cam_name +
                                ": expected a mapping, got " + NodeText(cam_node));
  }
  const YamlFields f(path, cam_node, cam_name, cam_line);

  std::string camera_model;
  NV_RETURN_IF_ERROR(f.String("camera_model", &camera_model));
  if (camera_model != "pinhole") {
    return f.Error("camera_model",
                   "unsupported camera model '" + camera_model + "' (only pinhole)");
  }
  std::string distortion_name;
  NV_RETURN_IF_ERROR(f.String("distortion_model", &distortion_name));
  auto model = ParseDistortionModel(distortion_name);
  if (!model.ok()) return f.Error("distortion_model", model.status().message());

  Vec4 dist = Vec4::Zero();
  if (*model == DistortionModel::kNone && !f.Has("distortion_coeffs")) {
    // Kalibr "none" needs no coefficients.
  } else {
    std::vector<double> d;
    NV_RETURN_IF_ERROR(f.DoubleList("distortion_coeffs", -1, &d));
    if (*model == DistortionModel::kNone && d.empty()) {
      // "distortion_coeffs: []" for an undistorted camera.
    } else if (d.size() != 4) {
      return f.Error("distortion_coeffs", "expected 4 numbers for distortion model '" +
                                              distortion_name + "', got " +
                                              std::to_string(d.size()));
    } else {
      dist << d[0], d[1], d[2], d[3];
    }
  }

  std::vector<double> intr;
  NV_RETURN_IF_ERROR(f.DoubleList("intrinsics", 4, &intr));
  std::vector<int> res;
  NV_RETURN_IF_ERROR(f.IntList("resolution", 2, &res));

  auto camera = Camera::Create(res[0], res[1], intr[0], intr[1], intr[2], intr[3], *model, dist);
  if (!camera.ok()) {
    // Point at the key that holds the rejected value.
    const std::string& msg = camera.status().message();
    std::string key = "intrinsics";
    if (msg.rfind("camera.width", 0) == 0 || msg.rfind("camera.height", 0) == 0) key = "resolution";
    if (msg.rfind("camera.distortion", 0) == 0) key = "distortion_coeffs";
    return f.Error(key, msg);
  }

  CameraCalibration calib;
  calib.camera = *camera;

  const bool has_cam_imu = f.Has("T_cam_imu");
  const bool has_imu_cam = f.Has("T_imu_cam");
  if (!has_cam_imu && !has_imu_cam) return f.Error("T_cam_imu", "missing key (or T_imu_cam)");
  if (has_cam_imu) {
    Mat4 T = Mat4::Identity();
    NV_RETURN_IF_ERROR(f.Matrix4("T_cam_imu", &T));
    NV_ASSIGN_OR_RETURN(const SE3d T_cam_imu, RigidFromMatrix(T, f, "T_cam_imu"));
    calib.T_imu_cam = T_cam_imu.inverse();
  }
  if (has_imu_cam) {
    Mat4 T = Mat4::Identity();
    NV_RETURN_IF_ERROR(f.Matrix4("T_imu_cam", &T));
    NV_ASSIGN_OR_RETURN(const SE3d T_imu_cam, RigidFromMatrix(T, f, "T_imu_cam"));
    if (has_cam_imu && !calib.T_imu_cam.isApprox(T_imu_cam, 1e-6))
      return f.Error("T_imu_cam", "is not the inverse of T_cam_imu");
    calib.T_imu_cam = T_imu_cam;
  }

  if (f.Has("timeshift_cam_imu"))
    NV_RETURN_IF_ERROR(f.Double("timeshift_cam_imu", &calib.time_offset_s));
  if (f.Has("rostopic")) NV_RETURN_IF_ERROR(f.String("rostopic", &calib.topic));
  return calib;
}

Result<ImuNoise> ReadKalibrImuImpl(const std::string& path) {
  NV_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  // The imu chain layout nests the values under imu0; Kalibr's input imu.yaml
  // has them at the top level.
  // (No Node assignment here: yaml-cpp's operator= rebinds the shared node.)
  const bool nested = root["imu0"].IsDefined();
  const YAML::Node imu = nested ? root["imu0"] : root;
  const std::string prefix = nested ? "imu0" : "";
  const int imu_line = nested ? KeyLine(root, "imu0") : 0;
  if (nested) {
    if (!imu.IsMap()) {
      return InvalidArgumentError(Where(path, imu_line) + ": imu0: expected a mapping, got " +
                                  NodeText(imu));
    }
  } else if (!root["accelerometer_noise_density"].IsDefined()) {
    return InvalidArgumentError(path + ": imu0: missing key (top-level keys: " + Keys(root) + ")");
  }
  const YamlFields f(path, imu, prefix, imu_line);
  ImuNoise noise;
  struct Field {
    const char* key;
    double* value;
  };
  const Field fields[] = {{"accelerometer_noise_density", &noise.accel_noise_density},
                          {"accelerometer_random_walk", &noise.accel_random_walk},
                          {"gyroscope_noise_density", &noise.gyro_noise_density},
                          {"gyroscope_random_walk", &noise.gyro_random_walk}};
  for (const Field& fd : fields) {
    NV_RETURN_IF_ERROR(f.Double(fd.key, fd.value));
    if (*fd.value < 0.0) return f.Error(fd.key, "must be >= 0, got " + G17(*fd.value));
  }
  NV_RETURN_IF_ERROR(f.Double("update_rate", &noise.rate_hz));
  if (noise.rate_hz <= 0.0)
    return f.Error("update_rate", "must be > 0 Hz, got " + G17(noise.rate_hz));
  return noise;
}

}  // namespace

// yaml-cpp reports through exceptions; none may leave this module.
Result<CameraCalibration> ReadKalibrCamchain(const std::string& path, const std::string& cam_name) {
  try {
    return ReadKalibrCamchainImpl(path, cam_name);
  } catch (const std::exception& e) {
    return InvalidArgumentError(path + ": " + cam_name + ": " + e.what());
  }
}

Result<ImuNoise> ReadKalibrImu(const std::string& path) {
  try {
    return ReadKalibrImuImpl(path);
  } catch (const std::exception& e) {
    return InvalidArgumentError(path + ": imu0: " + e.what());
  }
}

Status WriteKalibrCamchain(const std::string& path, const CameraCalibration& calib) {
  const Camera& cam = calib.camera;
  auto valid = Camera::Create(cam.width(), cam.height(), cam.fx(), cam.fy(), cam.cx(), cam.cy(),
                              cam.model(), cam.distortion());
  if (!valid.ok())
    return InvalidArgumentError(path + ": cannot write camera: " + valid.status().message());
  const Mat4 T = calib.T_imu_cam.inverse().matrix();
  if (!T.allFinite())
    return InvalidArgumentError(path + ": cannot write camera: T_imu_cam is not finite");
  if (!std::isfinite(calib.time_offset_s))
    return InvalidArgumentError(path + ": cannot write camera: time_offset_s is not finite");

  std::ostringstream os;
  os << "cam0:\n  T_cam_imu:\n";
  for (int r = 0; r < 4; ++r) {
    os << "  - [" << G17(T(r, 0)) << ", " << G17(T(r, 1)) << ", " << G17(T(r, 2)) << ", "
       << G17(T(r, 3)) << "]\n";
  }
  os << "  cam_overlaps: []\n";
  os << "  camera_model: pinhole\n";
  const Vec4 d = cam.distortion();
  if (cam.model() == DistortionModel::kNone) {
    os << "  distortion_coeffs: []\n";
  } else {
    os << "  distortion_coeffs: [" << G17(d[0]) << ", " << G17(d[1]) << ", " << G17(d[2]) << ", "
       << G17(d[3]) << "]\n";
  }
  os << "  distortion_model: " << DistortionModelName(cam.model()) << "\n";
  os << "  intrinsics: [" << G17(cam.fx()) << ", " << G17(cam.fy()) << ", " << G17(cam.cx()) << ", "
     << G17(cam.cy()) << "]\n";
  os << "  resolution: [" << cam.width() << ", " << cam.height() << "]\n";
  os << "  rostopic: " << PlainOrQuoted(calib.topic) << "\n";
  os << "  timeshift_cam_imu: " << G17(calib.time_offset_s) << "\n";
  return WriteFileText(path, os.str());
}

Status WriteKalibrImu(const std::string& path, const ImuNoise& noise, const std::string& topic) {
  const std::pair<const char*, double> values[] = {
      {"accelerometer_noise_density", noise.accel_noise_density},
      {"accelerometer_random_walk", noise.accel_random_walk},
      {"gyroscope_noise_density", noise.gyro_noise_density},
      {"gyroscope_random_walk", noise.gyro_random_walk}};
  for (const auto& [key, v] : values) {
    if (!std::isfinite(v) || v < 0.0)
      return InvalidArgumentError(path + ": cannot write imu0." + key +
                                  ": must be finite and >= 0, got " + G17(v));
  }
  if (!std::isfinite(noise.rate_hz) || noise.rate_hz <= 0.0)
    return InvalidArgumentError(path + ": cannot write imu0.update_rate: must be > 0, got " +
                                G17(noise.rate_hz));
  std::ostringstream os;
  os << "imu0:\n";
  os << "  T_i_b:\n";
  os << "  - [1.0, 0.0, 0.0, 0.0]\n  - [0.0, 1.0, 0.0, 0.0]\n  - [0.0, 0.0, 1.0, 0.0]\n"
        "  - [0.0, 0.0, 0.0, 1.0]\n";
  for (const auto& [key, v] : values) os << "  " << key << ": " << G17(v) << "\n";
  os << "  model: calibrated\n";
  os << "  rostopic: " << PlainOrQuoted(topic) << "\n";
  os << "  time_offset: 0.0\n";
  os << "  update_rate: " << G17(noise.rate_hz) << "\n";
  return WriteFileText(path, os.str());
}

}  // namespace nerfvins
