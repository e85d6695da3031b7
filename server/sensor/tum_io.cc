// TUM trajectory reader / writer and the format-sniffing trajectory reader
// (server/sensor/io.h).
//
// A TUM line is "t tx ty tz qx qy qz qw" (seconds, metres, Hamilton quaternion
// x y z w), optionally followed by the 12 covariance terms that ov_eval
// writes: the upper triangle of the 3x3 orientation covariance
// (xx xy xz yy yz zz), then that of the position covariance. Fields are
// separated by blanks; '#' starts a comment.
#include <cmath>
#include <filesystem>
#include <sstream>

#include "server/sensor/io.h"
#include "server/sensor/text_io.h"

namespace nerfvins {

using sensor_internal::Format;
using sensor_internal::ParseDouble;
using sensor_internal::ReadFileText;
using sensor_internal::SplitLines;
using sensor_internal::SplitWhitespace;
using sensor_internal::Trim;
using sensor_internal::Where;
using sensor_internal::WriteFileText;

namespace {

const char* const kTumColumns[20] = {"t",          "tx",         "ty",         "tz",
                                     "qx",         "qy",         "qz",         "qw",
                                     "cov_rot_xx", "cov_rot_xy", "cov_rot_xz", "cov_rot_yy",
                                     "cov_rot_yz", "cov_rot_zz", "cov_pos_xx", "cov_pos_xy",
                                     "cov_pos_xz", "cov_pos_yy", "cov_pos_yz", "cov_pos_zz"};

constexpr double kMaxQuatNormDefect = 1e-2;  // see asl_io.cc

// Symmetric 3x3 from its upper triangle (xx xy xz yy yz zz).
Mat3 FromUpperTriangle(const double* u) {
  Mat3 M;
  M << u[0], u[1], u[2], u[1], u[3], u[4], u[2], u[4], u[5];
  return M;
}

std::string G17(double v) { return Format("%.17g", v); }

// Strips a trailing "# comment" and surrounding blanks.
std::string StripComment(const std::string& line) {
  const size_t hash = line.find('#');
  return Trim(hash == std::string::npos ? line : line.substr(0, hash));
}

}  // namespace

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path) {
  NV_ASSIGN_OR_RETURN(const std::string text, ReadFileText(path));
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    return InvalidArgumentError(path + ": file is empty (expected lines 't tx ty tz qx qy qz qw')");
  std::vector<StampedPose> out;
  int prev_line = 0;
  for (const auto& line : SplitLines(text)) {
    const std::string data = StripComment(line.text);
    if (data.empty()) continue;
    const std::vector<std::string> f = SplitWhitespace(data);
    const std::string where = Where(path, line.number);
    if (f.size() != 8 && f.size() != 20) {
      return InvalidArgumentError(
          Format("%s: expected 8 columns (t tx ty tz qx qy qz qw) or 20 (plus the 12 "
                 "ov_eval covariance terms), got %zu",
                 where.c_str(), f.size()));
    }
    double v[20];
    for (size_t i = 0; i < f.size(); ++i) {
      if (!ParseDouble(f[i], &v[i]))
        return InvalidArgumentError(where + ": " + kTumColumns[i] + ": expected a number, got '" +
                                    f[i] + "'");
      if (!std::isfinite(v[i]))
        return InvalidArgumentError(where + ": " + kTumColumns[i] + ": non-finite value '" + f[i] +
                                    "'");
    }
    StampedPose pose;
    pose.t_s = v[0];
    if (!out.empty() && pose.t_s <= out.back().t_s) {
      return InvalidArgumentError(
          Format("%s: t: %.9f is %s the time %.9f of line %d (times must be strictly "
                 "increasing)",
                 where.c_str(), pose.t_s, pose.t_s == out.back().t_s ? "a duplicate of" : "before",
                 out.back().t_s, prev_line));
    }
    const double norm = std::sqrt(v[4] * v[4] + v[5] * v[5] + v[6] * v[6] + v[7] * v[7]);
    if (std::abs(norm - 1.0) > kMaxQuatNormDefect)
      return InvalidArgumentError(
          Format("%s: qx: quaternion (qx, qy, qz, qw) has norm %.6g, not 1", where.c_str(), norm));
    pose.T_world_body = SE3d(QuatFromXYZW(v[4], v[5], v[6], v[7]), Vec3(v[1], v[2], v[3]));
    if (f.size() == 20) {
      for (int block = 0; block < 2; ++block) {
        const int base = 8 + 6 * block;
        for (int d : {0, 3, 5}) {  // the variances xx, yy, zz
          if (v[base + d] < 0.0)
            return InvalidArgumentError(where + ": " + kTumColumns[base + d] +
                                        ": variance must be >= 0, got " + f[base + d]);
        }
      }
      pose.cov_rotation = FromUpperTriangle(&v[8]);
      pose.cov_position = FromUpperTriangle(&v[14]);
    }
    out.push_back(pose);
    prev_line = line.number;
  }
  return out;
}

Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  bool with_cov = !poses.empty();
  for (const auto& p : poses)
    with_cov = with_cov && p.cov_rotation.has_value() && p.cov_position.has_value();
  std::string text = "# timestamp(s) tx ty tz qx qy qz qw";
  if (with_cov) text += " Pr11 Pr12 Pr13 Pr22 Pr23 Pr33 Pt11 Pt12 Pt13 Pt22 Pt23 Pt33";
  text += "\n";
  text.reserve(poses.size() * (with_cov ? 480 : 200) + text.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    const StampedPose& s = poses[i];
    const Vec3& p = s.T_world_body.p();
    const Quat& q = s.T_world_body.q();
    if (!std::isfinite(s.t_s) || !p.allFinite() || !q.coeffs().allFinite())
      return InvalidArgumentError(
          Format("%s: cannot write poses[%zu]: non-finite value", path.c_str(), i));
    if (i > 0 && !(s.t_s > poses[i - 1].t_s)) {
      return InvalidArgumentError(
          Format("%s: cannot write poses[%zu]: t_s %.9f is not after %.9f of poses[%zu]",
                 path.c_str(), i, s.t_s, poses[i - 1].t_s, i - 1));
    }
    // %.9f keeps nanoseconds of ~1.6e9 s stamps (the double itself resolves
    // ~2e-7 s there, so the text reads back to the same double).
    text += Format("%.9f", s.t_s);
    for (double v : {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()}) text += " " + G17(v);
    if (with_cov) {
      for (const Mat3* C : {&*s.cov_rotation, &*s.cov_position}) {
        if (!C->allFinite() || (C->diagonal().array() < 0.0).any()) {
          return InvalidArgumentError(Format(
              "%s: cannot write poses[%zu]: covariance is non-finite or has a negative variance",
              path.c_str(), i));
        }
        for (double v : {(*C)(0, 0), (*C)(0, 1), (*C)(0, 2), (*C)(1, 1), (*C)(1, 2), (*C)(2, 2)})
          text += " " + G17(v);
      }
    }
    text += "\n";
  }
  return WriteFileText(path, text);
}

Result<std::vector<StampedPose>> ReadTrajectoryAnyFormat(const std::string& path) {
  NV_ASSIGN_OR_RETURN(const std::string text, ReadFileText(path));
  // The first data line decides: commas -> ASL ground-truth CSV, else TUM. A
  // file with only comments is ASL when its header has commas.
  bool asl = false;
  for (const auto& line : SplitLines(text)) {
    if (line.text[0] == '#') {
      if (!asl && line.text.find(',') != std::string::npos) asl = true;
      continue;
    }
    asl = line.text.find(',') != std::string::npos;
    break;
  }
  if (!asl) return ReadTumTrajectory(path);
  NV_ASSIGN_OR_RETURN(const std::vector<GroundTruthState> gt, ReadAslGroundTruthCsv(path));
  std::vector<StampedPose> out;
  out.reserve(gt.size());
  for (const auto& s : gt) {
    StampedPose p;
    p.t_s = NsToSec(s.t_ns);
    p.T_world_body = s.T_world_imu;
    out.push_back(p);
  }
  return out;
}

Result<Sim3d> ParseSim3dText(const std::string& text) {
  if (sensor_internal::Trim(text) == "identity") return Sim3d::Identity();
  std::istringstream in(text);
  std::vector<double> v;
  double x;
  while (in >> x) v.push_back(x);
  if (!in.eof() || (v.size() != 7 && v.size() != 8)) {
    return InvalidArgumentError("expected identity or \"x y z qx qy qz qw [s]\", got '" + text +
                                "'");
  }
  for (double e : v) {
    if (!std::isfinite(e)) return InvalidArgumentError("non-finite value in '" + text + "'");
  }
  const Quat q(v[6], v[3], v[4], v[5]);
  if (std::abs(q.norm() - 1.0) > 1e-3) {
    return InvalidArgumentError("the quaternion is not unit (norm " + std::to_string(q.norm()) +
                                ")");
  }
  const double scale = v.size() == 8 ? v[7] : 1.0;
  if (!(scale > 0)) return InvalidArgumentError("the scale must be > 0");
  return Sim3d(scale, q.normalized(), Vec3(v[0], v[1], v[2]));
}

Result<Sim3d> ReadSim3dArgument(const std::string& arg) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(arg, ec)) return ParseSim3dText(arg);
  NV_ASSIGN_OR_RETURN(const std::string text, sensor_internal::ReadFileText(arg));
  for (const sensor_internal::TextLine& line : sensor_internal::SplitLines(text)) {
    if (line.text.empty() || line.text[0] == '#') continue;
    Result<Sim3d> T = ParseSim3dText(line.text);
    if (!T.ok())
      return InvalidArgumentError(arg + ":" + std::to_string(line.number) + ": " +
                                  T.status().message());
    return T;
  }
  return InvalidArgumentError(arg + ": no pose line (\"x y z qx qy qz qw [s]\")");
}

}  // namespace nerfvins
