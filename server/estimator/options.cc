#include "server/estimator/options.h"

#include <yaml-cpp/yaml.h>

#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::estimator {
namespace {

std::string Rule(const std::string& path, const std::string& rule, double v) {
  std::ostringstream os;
  os << path << " must be " << rule << ", got " << v;
  return os.str();
}

// ---- one field list per struct, shared by the reader and the writer -------

template <typename V>
void VisitFields(V& v, StateOptions& o) {
  v("max_clones", &o.max_clones);
  v("fej", &o.fej);
  v("measurement_jacobians", &o.measurement_jacobians);
  v("calibrate_extrinsics", &o.calibrate_extrinsics);
  v("calibrate_time_offset", &o.calibrate_time_offset);
  v("sigma_extrinsic_rotation_rad", &o.sigma_extrinsic_rotation_rad);
  v("sigma_extrinsic_translation_m", &o.sigma_extrinsic_translation_m);
  v("sigma_time_offset_s", &o.sigma_time_offset_s);
  v("min_tracked_features", &o.min_tracked_features);
}
template <typename V>
void VisitFields(V& v, PropagatorOptions& o) {
  v("max_imu_gap_s", &o.max_imu_gap_s);
  v("max_imu_extrapolation_s", &o.max_imu_extrapolation_s);
  v("gravity", &o.gravity);
  v("gyro_noise_multiplier", &o.gyro_noise_multiplier);
  v("accel_noise_multiplier", &o.accel_noise_multiplier);
  v("gyro_walk_multiplier", &o.gyro_walk_multiplier);
  v("accel_walk_multiplier", &o.accel_walk_multiplier);
}
template <typename V>
void VisitFields(V& v, KltTrackerOptions& o) {
  v("num_features", &o.num_features);
  v("fast_threshold", &o.fast_threshold);
  v("grid_cols", &o.grid_cols);
  v("grid_rows", &o.grid_rows);
  v("min_pixel_distance", &o.min_pixel_distance);
  v("pyramid_levels", &o.pyramid_levels);
  v("window_size", &o.window_size);
  v("klt_max_iterations", &o.klt_max_iterations);
  v("klt_epsilon_px", &o.klt_epsilon_px);
  v("klt_min_eigen_threshold", &o.klt_min_eigen_threshold);
  v("histogram", &o.histogram);
  v("clahe_clip_limit", &o.clahe_clip_limit);
  v("clahe_tiles", &o.clahe_tiles);
  v("fb_threshold_px", &o.fb_threshold_px);
  v("border_px", &o.border_px);
  v("ransac_threshold_px", &o.ransac_threshold_px);
  v("ransac_confidence", &o.ransac_confidence);
  v("ransac_max_iterations", &o.ransac_max_iterations);
  v("ransac_min_features", &o.ransac_min_features);
}
template <typename V>
void VisitFields(V& v, TriangulationOptions& o) {
  v("min_depth", &o.min_depth);
  v("max_depth", &o.max_depth);
  v("max_condition", &o.max_condition);
  v("min_parallax_deg", &o.min_parallax_deg);
  v("max_iterations", &o.max_iterations);
  v("max_rms_sigma", &o.max_rms_sigma);
}
template <typename V>
void VisitFields(V& v, MsckfOptions& o) {
  v("pixel_sigma", &o.pixel_sigma);
  v("pixel_drift_sigma", &o.pixel_drift_sigma);
  v("chi2_multiplier", &o.chi2_multiplier);
  v("min_track_length", &o.min_track_length);
  v("per_view_gate", &o.per_view_gate);
  v.Section("triangulation", &o.triangulation);
}
template <typename V>
void VisitFields(V& v, SlamOptions& o) {
  v("max_features", &o.max_features);
  v("pixel_sigma", &o.pixel_sigma);
  v("pixel_drift_sigma", &o.pixel_drift_sigma);
  v("chi2_multiplier", &o.chi2_multiplier);
}
template <typename V>
void VisitFields(V& v, InitializerOptions& o) {
  v("window_s", &o.window_s);
  v("still_accel_std", &o.still_accel_std);
  v("still_gyro_std", &o.still_gyro_std);
  v("require_jerk", &o.require_jerk);
  v("jerk_accel_std", &o.jerk_accel_std);
  v("sigma_tilt_rad", &o.sigma_tilt_rad);
  v("sigma_yaw_rad", &o.sigma_yaw_rad);
  v("sigma_position_m", &o.sigma_position_m);
  v("sigma_velocity_mps", &o.sigma_velocity_mps);
  v("sigma_gyro_bias", &o.sigma_gyro_bias);
  v("sigma_accel_bias", &o.sigma_accel_bias);
}
template <typename V>
void VisitFields(V& v, ZuptOptions& o) {
  v("enabled", &o.enabled);
  v("only_at_beginning", &o.only_at_beginning);
  v("max_disparity_px", &o.max_disparity_px);
  v("max_velocity_mps", &o.max_velocity_mps);
  v("chi2_multiplier", &o.chi2_multiplier);
  v("noise_multiplier", &o.noise_multiplier);
  v("velocity_sigma", &o.velocity_sigma);
}
template <typename V>
void VisitFields(V& v, EstimatorOptions& o) {
  v("tracker_rotation_prior", &o.tracker_rotation_prior);
  v.Section("state", &o.state);
  v.Section("propagator", &o.propagator);
  v.Section("tracker", &o.tracker);
  v.Section("msckf", &o.msckf);
  v.Section("slam", &o.slam);
  v.Section("initializer", &o.initializer);
  v.Section("zupt", &o.zupt);
}

// Reader: the first error sticks.
class Reader {
 public:
  explicit Reader(YamlReader* r) : r_(r) {}
  template <typename T>
  void operator()(const char* key, T* out) {
    if (status_.ok()) status_ = r_->Get(key, out);
  }
  template <typename S>
  void Section(const char* key, S* s) {
    if (!status_.ok()) return;
    YamlReader child;
    status_ = r_->Child(key, &child);
    if (!status_.ok()) return;
    Reader sub(&child);
    VisitFields(sub, *s);
    status_ = sub.status_;
    if (status_.ok()) status_ = child.Finish();
  }
  Status status_;

 private:
  YamlReader* r_;
};

class Writer {
 public:
  explicit Writer(YAML::Emitter* e) : e_(e) {}
  template <typename T>
  void operator()(const char* key, T* v) {
    *e_ << YAML::Key << key << YAML::Value << *v;
  }
  template <typename S>
  void Section(const char* key, S* s) {
    *e_ << YAML::Key << key << YAML::Value << YAML::BeginMap;
    VisitFields(*this, *s);
    *e_ << YAML::EndMap;
  }

 private:
  YAML::Emitter* e_;
};

}  // namespace

Status StateOptions::Validate(const std::string& p) const {
  if (max_clones < 3 || max_clones > 60)
    return InvalidArgumentError(Rule(p + ".max_clones", "in [3, 60]", max_clones));
  // Upper bounds: session overrides come from clients (issue 17).
  if (!(sigma_extrinsic_rotation_rad > 0 && sigma_extrinsic_rotation_rad <= 10))
    return InvalidArgumentError(
        Rule(p + ".sigma_extrinsic_rotation_rad", "in (0, 10]", sigma_extrinsic_rotation_rad));
  if (!(sigma_extrinsic_translation_m > 0 && sigma_extrinsic_translation_m <= 10))
    return InvalidArgumentError(
        Rule(p + ".sigma_extrinsic_translation_m", "in (0, 10]", sigma_extrinsic_translation_m));
  if (!(sigma_time_offset_s > 0 && sigma_time_offset_s <= 1))
    return InvalidArgumentError(Rule(p + ".sigma_time_offset_s", "in (0, 1]", sigma_time_offset_s));
  if (auto m = ParseJacobianMode(measurement_jacobians); !m.ok())
    return InvalidArgumentError(p + ".measurement_jacobians: " + m.status().message());
  if (min_tracked_features < 0 || min_tracked_features > 10000)
    return InvalidArgumentError(
        Rule(p + ".min_tracked_features", "in [0, 10000]", min_tracked_features));
  return Status::Ok();
}

Status PropagatorOptions::Validate(const std::string& p) const {
  if (!(max_imu_gap_s > 0 && max_imu_gap_s <= 60))
    return InvalidArgumentError(Rule(p + ".max_imu_gap_s", "in (0, 60]", max_imu_gap_s));
  if (!(max_imu_extrapolation_s >= 0 && max_imu_extrapolation_s <= 1))
    return InvalidArgumentError(
        Rule(p + ".max_imu_extrapolation_s", "in [0, 1]", max_imu_extrapolation_s));
  if (!(gravity > 0 && gravity <= 100))
    return InvalidArgumentError(Rule(p + ".gravity", "in (0, 100]", gravity));
  const std::pair<const char*, double> m[] = {{"gyro_noise_multiplier", gyro_noise_multiplier},
                                              {"accel_noise_multiplier", accel_noise_multiplier},
                                              {"gyro_walk_multiplier", gyro_walk_multiplier},
                                              {"accel_walk_multiplier", accel_walk_multiplier}};
  for (const auto& [k, v] : m)
    if (!(v > 0 && v <= 1e4)) return InvalidArgumentError(Rule(p + "." + k, "in (0, 10000]", v));
  return Status::Ok();
}

Status EstimatorOptions::Validate() const {
  NV_RETURN_IF_ERROR(state.Validate("state"));
  NV_RETURN_IF_ERROR(propagator.Validate("propagator"));
  NV_RETURN_IF_ERROR(tracker.Validate());
  NV_RETURN_IF_ERROR(msckf.Validate("msckf"));
  NV_RETURN_IF_ERROR(slam.Validate("slam"));
  NV_RETURN_IF_ERROR(initializer.Validate("initializer"));
  NV_RETURN_IF_ERROR(zupt.Validate("zupt"));
  return Status::Ok();
}

Result<EstimatorOptions> LoadEstimatorOptionsFromString(const std::string& yaml,
                                                        const std::string& origin) {
  NV_ASSIGN_OR_RETURN(YAML::Node node, YamlReader::ParseString(yaml, origin));
  EstimatorOptions o;
  YamlReader root(node, "");
  Reader reader(&root);
  VisitFields(reader, o);
  Status st = reader.status_;
  if (st.ok()) st = root.Finish();
  if (st.ok()) st = o.Validate();
  if (!st.ok()) return st.WithContext(origin);
  return o;
}

Result<EstimatorOptions> LoadEstimatorOptions(const std::string& path) {
  NV_ASSIGN_OR_RETURN(YAML::Node node, YamlReader::ParseFile(path));
  EstimatorOptions o;
  YamlReader root(node, "");
  Reader reader(&root);
  VisitFields(reader, o);
  Status st = reader.status_;
  if (st.ok()) st = root.Finish();
  if (st.ok()) st = o.Validate();
  if (!st.ok()) return st.WithContext(path);
  return o;
}

std::string EstimatorOptionsToYaml(const EstimatorOptions& options) {
  EstimatorOptions o = options;
  YAML::Emitter e;
  e << YAML::BeginMap;
  Writer w(&e);
  VisitFields(w, o);
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace nerfvins::estimator
