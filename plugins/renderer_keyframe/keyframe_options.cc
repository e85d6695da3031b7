#include "plugins/renderer_keyframe/keyframe_options.h"

#include <cmath>
#include <sstream>

#include "nerfvins/sdk/yaml_reader.h"

namespace nerfvins::keyframe {

namespace {
std::string Num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

Status KeyframeRendererOptions::Validate() const {
  const SelectionWeights& w = selection;
  if (!(w.translation_weight >= 0.0) || !std::isfinite(w.translation_weight))
    return InvalidArgumentError(
        "keyframe.translation_weight must be finite and >= 0 (per metre), got " +
        Num(w.translation_weight));
  if (!(w.rotation_weight >= 0.0) || !std::isfinite(w.rotation_weight))
    return InvalidArgumentError(
        "keyframe.rotation_weight must be finite and >= 0 (per radian), got " +
        Num(w.rotation_weight));
  if (w.translation_weight == 0.0 && w.rotation_weight == 0.0)
    return InvalidArgumentError(
        "keyframe.translation_weight and keyframe.rotation_weight must not both be 0");
  if (!(w.max_angle_deg > 0.0 && w.max_angle_deg <= 180.0))
    return InvalidArgumentError("keyframe.max_angle_deg must be in (0, 180], got " +
                                Num(w.max_angle_deg));
  if (!(w.max_distance_m >= 0.0) || !std::isfinite(w.max_distance_m))
    return InvalidArgumentError(
        "keyframe.max_distance_m must be finite and >= 0 (0 = unlimited), got " +
        Num(w.max_distance_m));
  if (cache_size < 1 || cache_size > 100000)
    return InvalidArgumentError("keyframe.cache_size must be in [1, 100000], got " +
                                std::to_string(cache_size));
  if (interpolation != "auto" && interpolation != "nearest" && interpolation != "linear" &&
      interpolation != "cubic" && interpolation != "area")
    return InvalidArgumentError(
        "keyframe.interpolation must be auto, nearest, linear, cubic or area, got '" +
        interpolation + "'");
  return Status::Ok();
}

Status ApplyOptionsYaml(const std::string& yaml, KeyframeRendererOptions* options,
                        bool* map_dir_given) {
  if (map_dir_given) *map_dir_given = false;
  NV_ASSIGN_OR_RETURN(YAML::Node node, YamlReader::ParseString(yaml, "keyframe config"));
  if (node.IsDefined() && !node.IsNull() && !node.IsMap())
    return InvalidArgumentError("keyframe config must be a YAML mapping (key: value)");
  KeyframeRendererOptions o = *options;
  YamlReader r(node, "keyframe");
  const bool has_map = r.Has("map_dir");
  NV_RETURN_IF_ERROR(r.Get("map_dir", &o.map_dir));
  NV_RETURN_IF_ERROR(r.Get("translation_weight", &o.selection.translation_weight));
  NV_RETURN_IF_ERROR(r.Get("rotation_weight", &o.selection.rotation_weight));
  NV_RETURN_IF_ERROR(r.Get("max_angle_deg", &o.selection.max_angle_deg));
  NV_RETURN_IF_ERROR(r.Get("max_distance_m", &o.selection.max_distance_m));
  NV_RETURN_IF_ERROR(r.Get("cache_size", &o.cache_size));
  NV_RETURN_IF_ERROR(r.Get("preload", &o.preload));
  NV_RETURN_IF_ERROR(r.Get("interpolation", &o.interpolation));
  Status finish = r.Finish();
  if (!finish.ok())
    return InvalidArgumentError(
        finish.message() +
        " (keyframe accepts: map_dir, translation_weight, rotation_weight, "
        "max_angle_deg, max_distance_m, cache_size, preload, interpolation)");
  NV_RETURN_IF_ERROR(o.Validate());
  *options = o;
  if (map_dir_given) *map_dir_given = has_map;
  return Status::Ok();
}

}  // namespace nerfvins::keyframe
