// The map folder (docs/MAP_FORMAT.md): the one reader and writer of its files,
// shared by the map tool (nerfvins-map), the server's map catalog,
// nerfvins-run and the renderer plugins.
//
//   <map_dir>/map.yaml            MapYaml         ReadMapYaml / WriteMapYaml
//   <map_dir>/transforms.json     TransformsJson  ReadTransformsJson / WriteTransformsJson
//   <map_dir>/images/000012.png   keyframe images KeyframeImageName / ResolveMapPath /
//                                                 CheckKeyframeImages (decoding:
//                                                 nerfvins/sdk/map_images.h, OpenCV)
//   <map_dir>/<model_file>        the renderer's model, checked against map.yaml's
//                                 model_sha256: VerifyModelChecksum / OpenMapFolder
//
// Every error is a Status whose message starts with the file and names the key
// path ("/maps/room/map.yaml: renderer.nam: unknown key (did you mean 'name'?)",
// "/maps/room/transforms.json: frames[3].transform_matrix: expected 4 rows of 4
// numbers"); nothing throws.
//
// transforms.json is the instant-ngp / nerfstudio convention:
//   transform_matrix = T_map_cam * diag(1, -1, -1, 1)
// i.e. camera-to-map with OpenGL camera axes (x right, y up, z backwards), from
// our T_map_cam with OpenCV axes (x right, y down, z forward). Intrinsics at the
// top level (camera_model "OPENCV" radtan | "OPENCV_FISHEYE" equidistant |
// "PINHOLE" (also read: "SIMPLE_PINHOLE"), fl_x, fl_y, cx, cy, w, h, and
// k1 k2 p1 p2 | k1 k2 k3 k4), each of which a frame may override; pixel centres
// at integer coordinates. Frames: file_path, transform_matrix (4 rows of 4),
// timestamp_ns, index. Optional "nerfvins_scene_bounds": {"min": [x, y, z],
// "max": [x, y, z]} in map metres. Keys the format does not know (aabb_scale, ...)
// are ignored, so files of other tools load.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "nerfvins/sdk/camera.h"
#include "nerfvins/sdk/lie.h"
#include "nerfvins/sdk/status.h"

namespace nerfvins::map {

inline constexpr const char* kMapYamlFile = "map.yaml";
inline constexpr const char* kTransformsFile = "transforms.json";
inline constexpr const char* kMapFormat = "nerfvins-map";
inline constexpr int kMapVersion = 1;
inline constexpr const char* kFrameConvention = "map = world of the mapping run; z up; metres";

// ---------------------------------------------------------------------------
// map.yaml
// ---------------------------------------------------------------------------

/// map.yaml, key for key:
///
///   format: nerfvins-map              # optional; anything else is an error
///   version: 1                        # optional (absent = 1); others are refused
///   name: <map id>                    # optional (the server then uses the folder name)
///   description: <text>               # optional (the server lists it)
///   renderer: {name: <plugin>, version: "<plugin version>"}   # name required
///   model_file: <relative path>       # optional: the renderer's model
///   model_sha256: <64 hex digits>     # optional: SHA-256 of model_file
///   frame: {convention: "...", scale: 1.0}                    # scale > 0
///   keyframes: {count: N, source: gt | <pose file>, dataset: <path>}
///   build: {...}                      # the renderer's build_map metrics + the tool's
///
/// Any other key is an error naming it.
struct MapYaml {
  std::string name;         ///< "" = not given
  std::string description;  ///< "" = not given (not written)
  std::string renderer_name;
  std::string renderer_version;  ///< "" = not given
  std::string model_file;        ///< relative to the map folder; "" = none
  std::string model_sha256;      ///< lowercase hex; "" = none
  std::string frame_convention = kFrameConvention;
  double frame_scale = 1.0;  ///< metres per map unit
  int keyframe_count = 0;
  std::string keyframe_source;
  std::string keyframe_dataset;
  YAML::Node build = YAML::Node(YAML::NodeType::Map);
};

/// Writes map.yaml in the layout above (format and version first, the optional
/// keys only when set). INTERNAL naming the file if it cannot be written.
Status WriteMapYaml(const std::string& path, const MapYaml& map);

/// Reads and checks a map.yaml (the rules above). Unknown keys and a version
/// other than kMapVersion are INVALID_ARGUMENT; the message starts with the
/// file and names the key ("<path>: version: 2 is not supported (this build
/// reads map.yaml version 1)"). NOT_FOUND if the file cannot be opened.
Result<MapYaml> ReadMapYaml(const std::string& path);

/// Merges a renderer's build_map metrics YAML (a mapping) into *map: its
/// `model_file` key (relative, inside map_dir, an existing file) becomes the
/// top-level model_file and is checksummed into model_sha256; its `renderer`
/// key is dropped (map.yaml names the plugin already); every other key goes
/// under build. INVALID_ARGUMENT / NOT_FOUND otherwise.
Status MergeBuildMetrics(const std::string& metrics_yaml, const std::string& map_dir, MapYaml* map);

/// model_file must be a relative path that stays inside the map folder;
/// INVALID_ARGUMENT naming `what` otherwise. Returns it lexically normalized.
Result<std::string> CheckRelativeModelPath(const std::string& model_file, const std::string& what);

// ---------------------------------------------------------------------------
// transforms.json
// ---------------------------------------------------------------------------

struct MapFrame {
  int index = 0;             ///< "index" (default: the position in frames)
  std::string file_path;     ///< as written, relative to the map folder, e.g. images/000012.png
  int64_t timestamp_ns = 0;  ///< t_cam of the source image (0 if absent)
  SE3d T_map_cam;            ///< OpenCV camera axes
  /// The frame's own intrinsics, when the frame gives any intrinsics key (its
  /// keys over the top-level ones); absent: TransformsJson::camera.
  std::optional<Camera> camera;
};

struct SceneBounds {
  Vec3 min = Vec3::Zero();
  Vec3 max = Vec3::Zero();
};

struct TransformsJson {
  /// The top-level camera (if the top level has no intrinsics, the first
  /// frame's camera).
  Camera camera;
  std::vector<MapFrame> frames;
  std::optional<SceneBounds> bounds;

  /// The camera of frame i (its own, else the top-level one).
  const Camera& CameraOf(size_t i) const { return frames[i].camera ? *frames[i].camera : camera; }
};

/// The OpenGL camera-to-map matrix of T_map_cam, and back. PoseFromGlMatrix
/// fails unless the matrix is finite, its last row is (0, 0, 0, 1) (1e-9) and
/// its rotation block is orthonormal with det +1 (1e-6).
Mat4 GlMatrixFromPose(const SE3d& T_map_cam);
Result<SE3d> PoseFromGlMatrix(const Mat4& transform_matrix);

/// "OPENCV" | "OPENCV_FISHEYE" | "PINHOLE" for a distortion model.
const char* CameraModelName(DistortionModel model);

/// Writes transforms.json: the top-level camera, the bounds if set, and per
/// frame file_path, transform_matrix, timestamp_ns, index (+ the frame's own
/// intrinsics when MapFrame::camera is set). Doubles with the shortest text
/// that round-trips (pose -> JSON -> pose to the last bit of the matrix);
/// keys in alphabetical order; 2-space indent.
Status WriteTransformsJson(const std::string& path, const TransformsJson& transforms);

/// Reads transforms.json (this format or another tool's with the same
/// convention; keys the format does not know are ignored). At least one frame;
/// every file_path a string; scene bounds with max >= min. NOT_FOUND if the file
/// cannot be opened; INVALID_ARGUMENT naming the file and key path otherwise.
Result<TransformsJson> ReadTransformsJson(const std::string& path);

// ---------------------------------------------------------------------------
// Keyframe images
// ---------------------------------------------------------------------------

/// "images/000012.png": the file nerfvins-map build writes for keyframe 12.
std::string KeyframeImageName(int index);

/// <map_dir>/<file_path>, lexically normalized; an absolute file_path is kept.
std::string ResolveMapPath(const std::string& map_dir, const std::string& file_path);

/// NOT_FOUND "<map_dir>/transforms.json: frames[3].file_path: image '<path>'
/// not found" for the first frame whose image file does not exist.
Status CheckKeyframeImages(const std::string& map_dir, const TransformsJson& transforms);

// ---------------------------------------------------------------------------
// The model checksum
// ---------------------------------------------------------------------------

/// SHA-256 of model files, remembered per (path, size, modification time): a
/// file is hashed again only when one of them changes, so a server that opens
/// many sessions on one map hashes its model once. Thread-safe.
class ModelChecksumCache {
 public:
  /// The cache of this process (of this copy of the SDK: each plugin library
  /// links its own).
  static ModelChecksumCache& Global();

  /// OK if the file at `path` has the SHA-256 `expected` (lowercase hex).
  /// DATA_LOSS naming the file and both digests on a mismatch, NOT_FOUND if
  /// the file is missing. `map_yaml` names the map.yaml that gave `expected`
  /// (for the message). *actual (if given) receives the file's digest.
  Status Verify(const std::string& path, const std::string& expected, const std::string& map_yaml,
                std::string* actual = nullptr);

  /// How many times a file was read and hashed (tests, logs).
  int files_hashed() const;

 private:
  struct Entry {
    uintmax_t size = 0;
    int64_t mtime_ns = 0;
    std::string sha256;
  };
  mutable std::mutex mu_;
  std::map<std::string, Entry> entries_;  // by canonical path
  int files_hashed_ = 0;
};

/// Checks <map_dir>/<map.model_file> against map.model_sha256 (OK when
/// map.yaml names no model file or no checksum). cache NULL: the process's.
Status VerifyModelChecksum(const std::string& map_dir, const MapYaml& map,
                           ModelChecksumCache* cache = nullptr);

/// What a host does before it hands a map folder to a renderer's load_map:
/// reads <map_dir>/map.yaml (NOT_FOUND if there is none) and verifies the
/// model checksum (once per model file version, through `cache`; NULL: the
/// process's). Used by the server's map catalog, nerfvins-run and
/// nerfvins-map render.
Result<MapYaml> OpenMapFolder(const std::string& map_dir, ModelChecksumCache* cache = nullptr);

}  // namespace nerfvins::map
