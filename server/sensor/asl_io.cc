// EuRoC / ASL dataset readers and writers (server/sensor/io.h).
//
// CSV rules shared by every file: '#' starts a comment line (the header), blank
// lines are skipped, LF or CRLF line ends, blanks around fields are ignored.
// Every row has exactly the file's column count; timestamps are integer
// nanoseconds and strictly increasing; every number is finite.
#include <cinttypes>
#include <cmath>
#include <filesystem>
#include <functional>

#include "server/sensor/io.h"
#include "server/sensor/text_io.h"

namespace nerfvins {

namespace fs = std::filesystem;
using sensor_internal::Format;
using sensor_internal::ParseDouble;
using sensor_internal::ParseInt64;
using sensor_internal::ReadFileText;
using sensor_internal::SplitFields;
using sensor_internal::SplitLines;
using sensor_internal::Where;
using sensor_internal::WriteFileText;

namespace {

const std::vector<std::string> kImuColumns = {"timestamp [ns]", "w_RS_S_x", "w_RS_S_y", "w_RS_S_z",
                                              "a_RS_S_x",       "a_RS_S_y", "a_RS_S_z"};
const std::vector<std::string> kCameraColumns = {"timestamp [ns]", "filename"};
const std::vector<std::string> kGroundTruthColumns = {
    "timestamp [ns]", "p_RS_R_x",   "p_RS_R_y",   "p_RS_R_z",   "q_RS_w",    "q_RS_x",
    "q_RS_y",         "q_RS_z",     "v_RS_R_x",   "v_RS_R_y",   "v_RS_R_z",  "b_w_RS_S_x",
    "b_w_RS_S_y",     "b_w_RS_S_z", "b_a_RS_S_x", "b_a_RS_S_y", "b_a_RS_S_z"};

const char kImuHeader[] =
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";
const char kCameraHeader[] = "#timestamp [ns],filename";
const char kGroundTruthHeader[] =
    "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], "
    "q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], "
    "b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], "
    "b_a_RS_S_z [m s^-2]";

// Largest accepted deviation of a stored quaternion's norm from 1. Files keep
// ~6 digits; a larger defect means the columns are not a quaternion (e.g. the
// x, y, z, w order of TUM in a w-first file still has norm 1, but a shifted
// column does not).
constexpr double kMaxQuatNormDefect = 1e-2;

// One parsed CSV row: the line number and its fields, with helpers that
// produce "<file>:<line>: <column>: <what>" errors.
class CsvRow {
 public:
  CsvRow(const std::string& file, int line, std::vector<std::string> fields,
         const std::vector<std::string>& names)
      : file_(file), line_(line), fields_(std::move(fields)), names_(names) {}

  int line() const { return line_; }
  const std::string& field(int i) const { return fields_[i]; }

  Status Error(int col, const std::string& what) const {
    return InvalidArgumentError(Where(file_, line_) + ": " + names_[col] + ": " + what);
  }

  Status Int64(int col, int64_t* out) const {
    if (!ParseInt64(fields_[col], out))
      return Error(col, "expected an integer (nanoseconds), got '" + fields_[col] + "'");
    return Status::Ok();
  }

  Status Double(int col, double* out) const {
    if (!ParseDouble(fields_[col], out))
      return Error(col, "expected a number, got '" + fields_[col] + "'");
    if (!std::isfinite(*out)) return Error(col, "non-finite value '" + fields_[col] + "'");
    return Status::Ok();
  }

  Status Vec(int col, Vec3* out) const {
    for (int i = 0; i < 3; ++i) NV_RETURN_IF_ERROR(Double(col + i, &(*out)[i]));
    return Status::Ok();
  }

 private:
  const std::string& file_;
  int line_;
  std::vector<std::string> fields_;
  const std::vector<std::string>& names_;
};

// Reads a CSV file with `names.size()` columns whose first column is a
// strictly increasing int64 timestamp, calling `on_row` for every data row.
Status ForEachCsvRow(const std::string& path, const std::vector<std::string>& names,
                     const std::function<Status(const CsvRow&, int64_t t_ns)>& on_row) {
  NV_ASSIGN_OR_RETURN(const std::string text, ReadFileText(path));
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    return InvalidArgumentError(path +
                                ": file is empty (expected a '#' header line and data rows)");
  int64_t prev_t = 0;
  int prev_line = 0;
  for (const auto& line : SplitLines(text)) {
    if (line.text[0] == '#') continue;
    std::vector<std::string> fields = SplitFields(line.text, ',');
    if (fields.size() != names.size()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      return InvalidArgumentError(Format("%s: expected %zu comma-separated columns (%s), got %zu",
                                         Where(path, line.number).c_str(), names.size(),
                                         list.c_str(), fields.size()));
    }
    const CsvRow row(path, line.number, std::move(fields), names);
    int64_t t_ns = 0;
    NV_RETURN_IF_ERROR(row.Int64(0, &t_ns));
    if (prev_line > 0 && t_ns <= prev_t) {
      return row.Error(
          0, Format("%" PRId64 " is %s the stamp %" PRId64 " of line %d (stamps must be "
                    "strictly increasing)",
                    t_ns, t_ns == prev_t ? "a duplicate of" : "before", prev_t, prev_line));
    }
    prev_t = t_ns;
    prev_line = line.number;
    NV_RETURN_IF_ERROR(on_row(row, t_ns));
  }
  return Status::Ok();
}

Result<std::vector<ImageRecord>> ReadCameraCsv(const std::string& path,
                                               const std::string& image_dir,
                                               bool check_images_exist) {
  std::vector<ImageRecord> out;
  std::error_code ec;
  const fs::path dir = fs::absolute(image_dir, ec);
  if (ec) return InvalidArgumentError(image_dir + ": invalid image folder: " + ec.message());
  NV_RETURN_IF_ERROR(
      ForEachCsvRow(path, kCameraColumns, [&](const CsvRow& row, int64_t t_ns) -> Status {
        const std::string& name = row.field(1);
        if (name.empty()) return row.Error(1, "empty file name");
        const fs::path image = (dir / name).lexically_normal();  // an absolute name stays as is
        if (check_images_exist && !fs::is_regular_file(image, ec))
          return Status(StatusCode::kNotFound, Where(path, row.line()) + ": filename: image '" +
                                                   image.string() + "' not found");
        out.push_back({t_ns, image.string()});
        return Status::Ok();
      }));
  return out;
}

// Validates what a writer is about to write: strictly increasing stamps.
Status CheckIncreasing(const std::string& path, const char* what, size_t i, int64_t t,
                       int64_t prev) {
  if (i > 0 && t <= prev) {
    return InvalidArgumentError(Format("%s: cannot write %s[%zu]: t_ns %" PRId64
                                       " is not after %" PRId64 " of %s[%zu]",
                                       path.c_str(), what, i, t, prev, what, i - 1));
  }
  return Status::Ok();
}

std::string G17(double v) { return Format("%.17g", v); }

}  // namespace

Result<std::vector<ImuSample>> ReadAslImuCsv(const std::string& path) {
  std::vector<ImuSample> out;
  NV_RETURN_IF_ERROR(
      ForEachCsvRow(path, kImuColumns, [&](const CsvRow& row, int64_t t_ns) -> Status {
        ImuSample s;
        s.t_ns = t_ns;
        NV_RETURN_IF_ERROR(row.Vec(1, &s.gyro));
        NV_RETURN_IF_ERROR(row.Vec(4, &s.accel));
        out.push_back(s);
        return Status::Ok();
      }));
  return out;
}

Result<std::vector<ImageRecord>> ReadAslCameraCsv(const std::string& path,
                                                  const std::string& image_dir) {
  return ReadCameraCsv(path, image_dir, /*check_images_exist=*/false);
}

Result<std::vector<GroundTruthState>> ReadAslGroundTruthCsv(const std::string& path) {
  std::vector<GroundTruthState> out;
  NV_RETURN_IF_ERROR(
      ForEachCsvRow(path, kGroundTruthColumns, [&](const CsvRow& row, int64_t t_ns) -> Status {
        GroundTruthState s;
        s.t_ns = t_ns;
        Vec3 p;
        NV_RETURN_IF_ERROR(row.Vec(1, &p));
        double qw = 0, qx = 0, qy = 0, qz = 0;
        NV_RETURN_IF_ERROR(row.Double(4, &qw));
        NV_RETURN_IF_ERROR(row.Double(5, &qx));
        NV_RETURN_IF_ERROR(row.Double(6, &qy));
        NV_RETURN_IF_ERROR(row.Double(7, &qz));
        const double norm = std::sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
        if (std::abs(norm - 1.0) > kMaxQuatNormDefect)
          return row.Error(
              4, Format("quaternion (q_RS_w, q_RS_x, q_RS_y, q_RS_z) has norm %.6g, not 1", norm));
        s.T_world_imu = SE3d(Quat(qw, qx, qy, qz), p);
        NV_RETURN_IF_ERROR(row.Vec(8, &s.v_world_imu));
        NV_RETURN_IF_ERROR(row.Vec(11, &s.bias_gyro));
        NV_RETURN_IF_ERROR(row.Vec(14, &s.bias_accel));
        out.push_back(s);
        return Status::Ok();
      }));
  return out;
}

Result<AslDataset> ReadAslDataset(const std::string& root, const AslReadOptions& options) {
  std::error_code ec;
  fs::path base = fs::absolute(root, ec);
  if (ec || !fs::is_directory(base, ec)) return NotFoundError(root + ": dataset folder not found");
  base = base.lexically_normal();
  if (!base.has_filename()) base = base.parent_path();  // strip a trailing '/'
  fs::path mav0;
  if (fs::is_directory(base / "mav0", ec)) {
    mav0 = base / "mav0";
  } else if (base.filename() == "mav0" || fs::exists(base / "imu0" / "data.csv", ec)) {
    mav0 = base;
  } else {
    return NotFoundError(root + ": not an ASL dataset (no mav0/ folder; expected " +
                         (base / "mav0" / "imu0" / "data.csv").string() + ")");
  }

  AslDataset ds;
  ds.root = mav0.parent_path().string();
  NV_ASSIGN_OR_RETURN(ds.imu, ReadAslImuCsv((mav0 / "imu0" / "data.csv").string()));
  NV_ASSIGN_OR_RETURN(ds.cam0,
                      ReadCameraCsv((mav0 / "cam0" / "data.csv").string(),
                                    (mav0 / "cam0" / "data").string(), options.check_images_exist));
  const fs::path gt = mav0 / "state_groundtruth_estimate0" / "data.csv";
  if (options.read_groundtruth && fs::exists(gt, ec)) {
    NV_ASSIGN_OR_RETURN(ds.groundtruth, ReadAslGroundTruthCsv(gt.string()));
  }
  return ds;
}

Status WriteAslImuCsv(const std::string& path, const std::vector<ImuSample>& imu) {
  std::string text = std::string(kImuHeader) + "\n";
  text.reserve(imu.size() * 140 + text.size());
  for (size_t i = 0; i < imu.size(); ++i) {
    const ImuSample& s = imu[i];
    NV_RETURN_IF_ERROR(CheckIncreasing(path, "imu", i, s.t_ns, i > 0 ? imu[i - 1].t_ns : 0));
    if (!s.gyro.allFinite() || !s.accel.allFinite())
      return InvalidArgumentError(
          Format("%s: cannot write imu[%zu]: non-finite gyro or accel", path.c_str(), i));
    text += Format("%" PRId64 ",%s,%s,%s,%s,%s,%s\n", s.t_ns, G17(s.gyro.x()).c_str(),
                   G17(s.gyro.y()).c_str(), G17(s.gyro.z()).c_str(), G17(s.accel.x()).c_str(),
                   G17(s.accel.y()).c_str(), G17(s.accel.z()).c_str());
  }
  return WriteFileText(path, text);
}

Status WriteAslCameraCsv(const std::string& path, const std::vector<int64_t>& stamps_ns) {
  std::string text = std::string(kCameraHeader) + "\n";
  for (size_t i = 0; i < stamps_ns.size(); ++i) {
    NV_RETURN_IF_ERROR(
        CheckIncreasing(path, "stamps_ns", i, stamps_ns[i], i > 0 ? stamps_ns[i - 1] : 0));
    text += Format("%" PRId64 ",%" PRId64 ".png\n", stamps_ns[i], stamps_ns[i]);
  }
  return WriteFileText(path, text);
}

Status WriteAslGroundTruthCsv(const std::string& path, const std::vector<GroundTruthState>& gt) {
  std::string text = std::string(kGroundTruthHeader) + "\n";
  for (size_t i = 0; i < gt.size(); ++i) {
    const GroundTruthState& s = gt[i];
    NV_RETURN_IF_ERROR(CheckIncreasing(path, "groundtruth", i, s.t_ns, i > 0 ? gt[i - 1].t_ns : 0));
    const Vec3& p = s.T_world_imu.p();
    const Quat& q = s.T_world_imu.q();
    if (!p.allFinite() || !q.coeffs().allFinite() || !s.v_world_imu.allFinite() ||
        !s.bias_gyro.allFinite() || !s.bias_accel.allFinite()) {
      return InvalidArgumentError(
          Format("%s: cannot write groundtruth[%zu]: non-finite value", path.c_str(), i));
    }
    text += Format("%" PRId64, s.t_ns);
    const double values[16] = {p.x(),
                               p.y(),
                               p.z(),
                               q.w(),
                               q.x(),
                               q.y(),
                               q.z(),
                               s.v_world_imu.x(),
                               s.v_world_imu.y(),
                               s.v_world_imu.z(),
                               s.bias_gyro.x(),
                               s.bias_gyro.y(),
                               s.bias_gyro.z(),
                               s.bias_accel.x(),
                               s.bias_accel.y(),
                               s.bias_accel.z()};
    for (double v : values) text += "," + G17(v);
    text += "\n";
  }
  return WriteFileText(path, text);
}

}  // namespace nerfvins
