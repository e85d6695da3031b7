// Adapters from plugin instances (C ABI) to the estimator's interfaces.
#include <cstring>
#include <exception>
#include <new>

#include "server/plugin_host/conversions.h"
#include "server/plugin_host/plugin_host.h"

namespace nerfvins {

namespace {

constexpr int32_t kMaxSide = 16384;
constexpr int32_t kMaxFeatures = 10'000'000;
constexpr int32_t kMaxDescriptorSize = 1 << 16;

/// The plugin's message, never empty.
std::string SafeMessage(const char* (*last_error)(void*), void* handle) {
  const char* m = last_error ? last_error(handle) : nullptr;
  if (m == nullptr) return "(the plugin returned a NULL error message)";
  if (*m == '\0') return "(the plugin returned an empty error message)";
  return m;
}

/// A plugin-reported failure: the plugin's code (same numbers as gRPC) and
/// "<label>: <call>: <message>".
Status PluginStatus(int code, const std::string& message) {
  const StatusCode sc = FromNvStatus(code);
  if (sc == StatusCode::kOk) return InternalError(message + " (the plugin failed with status 0)");
  if (sc == StatusCode::kUnknown && code != static_cast<int>(StatusCode::kUnknown))
    return Status(StatusCode::kUnknown,
                  message + " (unknown status code " + std::to_string(code) + ")");
  return Status(sc, message);
}

struct ProgressContext {
  const ProgressFn* fn = nullptr;
  std::string error;  // an exception thrown by the callback
};

int ProgressTrampoline(void* user, double fraction, const char* message) {
  auto* ctx = static_cast<ProgressContext*>(user);
  try {
    return (*ctx->fn)(fraction, message ? std::string(message) : std::string()) ? 0 : 1;
  } catch (const std::exception& e) {
    ctx->error = e.what();
  } catch (...) {
    ctx->error = "unknown exception";
  }
  return 1;  // cancel: exceptions never cross into the plugin
}

}  // namespace

// ---------------------------------------------------------------------------
// PluginRenderer
// ---------------------------------------------------------------------------

PluginRenderer::PluginRenderer(std::shared_ptr<const PluginLibrary> library, void* handle)
    : library_(std::move(library)), handle_(handle) {}

PluginRenderer::~PluginRenderer() {
  if (handle_ != nullptr) library_->renderer()->destroy(handle_);
}

Result<std::unique_ptr<PluginRenderer>> PluginRenderer::Create(
    std::shared_ptr<const PluginLibrary> library, const std::string& config_yaml) {
  if (library == nullptr) return InvalidArgumentError("PluginRenderer::Create: library is NULL");
  const nv_renderer_vtable_v1* vt = library->renderer();
  if (vt == nullptr) return InvalidArgumentError(library->Label() + " is not a renderer plugin");
  void* handle = nullptr;
  const int rc = vt->create(config_yaml.c_str(), &handle);
  if (rc != NV_OK) {
    const std::string msg = SafeMessage(vt->last_error, nullptr);
    if (handle != nullptr) vt->destroy(handle);
    return PluginStatus(rc, library->Label() + ": create failed: " + msg);
  }
  if (handle == nullptr)
    return InternalError(library->Label() + ": create returned OK but no instance");
  try {
    return std::unique_ptr<PluginRenderer>(new PluginRenderer(std::move(library), handle));
  } catch (const std::bad_alloc&) {
    vt->destroy(handle);
    return ResourceExhaustedError("out of memory creating a renderer adapter");
  }
}

std::string PluginRenderer::name() const { return library_->info().name; }

Status PluginRenderer::PluginError(const char* call, int code) const {
  return PluginStatus(code, library_->Label() + ": " + call + ": " +
                                SafeMessage(library_->renderer()->last_error, handle_));
}

Status PluginRenderer::LoadMap(const std::string& map_dir) {
  const int rc = library_->renderer()->load_map(handle_, map_dir.c_str());
  if (rc != NV_OK) return PluginError("load_map", rc);
  return Status::Ok();
}

Status PluginRenderer::Configure(const std::string& config_yaml) {
  const int rc = library_->renderer()->configure(handle_, config_yaml.c_str());
  if (rc != NV_OK) return PluginError("configure", rc);
  return Status::Ok();
}

Result<RenderedView> PluginRenderer::Render(const SE3d& T_map_render, const Camera& camera) {
  const nv_pose pose = ToNvPose(T_map_render);
  const nv_camera cam = ToNvCamera(camera);
  nv_render_result out;
  std::memset(&out, 0, sizeof(out));
  const int rc = library_->renderer()->render(handle_, &pose, &cam, &out);
  if (rc != NV_OK) return PluginError("render", rc);

  const std::string bad = library_->Label() + ": render returned an invalid result: ";
  if (out.width < 1 || out.height < 1 || out.width > kMaxSide || out.height > kMaxSide)
    return InternalError(bad + "size " + std::to_string(out.width) + "x" +
                         std::to_string(out.height));
  if (out.rgb == nullptr) return InternalError(bad + "rgb is NULL");
  if (out.camera.width != out.width || out.camera.height != out.height)
    return InternalError(bad + "camera size " + std::to_string(out.camera.width) + "x" +
                         std::to_string(out.camera.height) + " differs from the image size " +
                         std::to_string(out.width) + "x" + std::to_string(out.height));
  Result<SE3d> T_rendered = FromNvPose(out.T_map_rendered, "T_map_rendered");
  if (!T_rendered.ok()) return InternalError(bad + T_rendered.status().message());
  Result<Camera> rendered_camera = FromNvCamera(out.camera, "camera");
  if (!rendered_camera.ok()) return InternalError(bad + rendered_camera.status().message());

  RenderedView view;
  try {
    // Copy the plugin-owned buffers: they are valid only until the next call.
    view.rgb = cv::Mat(out.height, out.width, CV_8UC3, const_cast<uint8_t*>(out.rgb)).clone();
    if (out.depth != nullptr)
      view.depth = cv::Mat(out.height, out.width, CV_32FC1, const_cast<float*>(out.depth)).clone();
  } catch (const std::exception& e) {
    return ResourceExhaustedError(library_->Label() +
                                  ": render: cannot copy the result: " + e.what());
  }
  view.T_map_rendered = *T_rendered;
  view.camera = *rendered_camera;
  return view;
}

// ---------------------------------------------------------------------------
// PluginDescriptorExtractor
// ---------------------------------------------------------------------------

PluginDescriptorExtractor::PluginDescriptorExtractor(std::shared_ptr<const PluginLibrary> library,
                                                     void* handle)
    : library_(std::move(library)), handle_(handle) {}

PluginDescriptorExtractor::~PluginDescriptorExtractor() {
  if (handle_ != nullptr) library_->descriptor()->destroy(handle_);
}

Result<std::unique_ptr<PluginDescriptorExtractor>> PluginDescriptorExtractor::Create(
    std::shared_ptr<const PluginLibrary> library, const std::string& config_yaml) {
  if (library == nullptr)
    return InvalidArgumentError("PluginDescriptorExtractor::Create: library is NULL");
  const nv_descriptor_vtable_v1* vt = library->descriptor();
  if (vt == nullptr) return InvalidArgumentError(library->Label() + " is not a descriptor plugin");
  void* handle = nullptr;
  const int rc = vt->create(config_yaml.c_str(), &handle);
  if (rc != NV_OK) {
    const std::string msg = SafeMessage(vt->last_error, nullptr);
    if (handle != nullptr) vt->destroy(handle);
    return PluginStatus(rc, library->Label() + ": create failed: " + msg);
  }
  if (handle == nullptr)
    return InternalError(library->Label() + ": create returned OK but no instance");
  try {
    return std::unique_ptr<PluginDescriptorExtractor>(
        new PluginDescriptorExtractor(std::move(library), handle));
  } catch (const std::bad_alloc&) {
    vt->destroy(handle);
    return ResourceExhaustedError("out of memory creating a descriptor adapter");
  }
}

std::string PluginDescriptorExtractor::name() const { return library_->info().name; }

Status PluginDescriptorExtractor::PluginError(const char* call, int code) const {
  return PluginStatus(code, library_->Label() + ": " + call + ": " +
                                SafeMessage(library_->descriptor()->last_error, handle_));
}

Status PluginDescriptorExtractor::Configure(const std::string& config_yaml) {
  const int rc = library_->descriptor()->configure(handle_, config_yaml.c_str());
  if (rc != NV_OK) return PluginError("configure", rc);
  return Status::Ok();
}

Result<FeatureSet> PluginDescriptorExtractor::DetectAndDescribe(const cv::Mat& image,
                                                                const cv::Mat& mask,
                                                                int max_features) {
  NV_ASSIGN_OR_RETURN(const nv_image img, ToNvImageView(image, "image"));
  nv_image msk{};
  if (!mask.empty()) {
    if (mask.type() != CV_8UC1)
      return InvalidArgumentError("mask must be CV_8UC1, got type " + std::to_string(mask.type()));
    if (mask.size() != image.size())
      return InvalidArgumentError("mask is " + std::to_string(mask.cols) + "x" +
                                  std::to_string(mask.rows) + " but the image is " +
                                  std::to_string(image.cols) + "x" + std::to_string(image.rows));
    NV_ASSIGN_OR_RETURN(msk, ToNvImageView(mask, "mask"));
  }
  nv_features out;
  std::memset(&out, 0, sizeof(out));
  const int rc = library_->descriptor()->detect_describe(
      handle_, &img, mask.empty() ? nullptr : &msk, max_features, &out);
  if (rc != NV_OK) return PluginError("detect_describe", rc);

  const std::string bad = library_->Label() + ": detect_describe returned an invalid result: ";
  if (out.count < 0 || out.count > kMaxFeatures)
    return InternalError(bad + "count " + std::to_string(out.count));
  if (out.descriptor_type != NV_DESC_U8 && out.descriptor_type != NV_DESC_F32)
    return InternalError(bad + "descriptor_type " + std::to_string(out.descriptor_type));
  if (out.norm_type != NV_NORM_HAMMING && out.norm_type != NV_NORM_L2)
    return InternalError(bad + "norm_type " + std::to_string(out.norm_type));
  if (out.norm_type == NV_NORM_HAMMING && out.descriptor_type != NV_DESC_U8)
    return InternalError(bad + "Hamming norm needs uint8 descriptors");
  if (out.descriptor_size < 1 || out.descriptor_size > kMaxDescriptorSize)
    return InternalError(bad + "descriptor_size " + std::to_string(out.descriptor_size));
  if (out.count > 0 && (out.keypoints == nullptr || out.descriptors == nullptr))
    return InternalError(bad + "keypoints or descriptors is NULL with count " +
                         std::to_string(out.count));

  FeatureSet features;
  try {
    features.keypoints.reserve(out.count);
    for (int32_t i = 0; i < out.count; ++i) {
      const nv_keypoint& k = out.keypoints[i];
      features.keypoints.emplace_back(cv::Point2f(k.x, k.y), k.size, k.angle, k.response, k.octave);
    }
    const int type = out.descriptor_type == NV_DESC_U8 ? CV_8U : CV_32F;
    if (out.count > 0) {
      features.descriptors =
          cv::Mat(out.count, out.descriptor_size, type, const_cast<void*>(out.descriptors)).clone();
    } else {
      features.descriptors = cv::Mat(0, out.descriptor_size, type);
    }
  } catch (const std::exception& e) {
    return ResourceExhaustedError(library_->Label() +
                                  ": detect_describe: cannot copy the result: " + e.what());
  }
  features.norm_type = out.norm_type == NV_NORM_HAMMING ? cv::NORM_HAMMING : cv::NORM_L2;
  return features;
}

// ---------------------------------------------------------------------------
// BuildMap
// ---------------------------------------------------------------------------

Result<std::string> BuildMap(const PluginLibrary& library, const BuildMapRequest& request) {
  const nv_renderer_vtable_v1* vt = library.renderer();
  if (vt == nullptr) return InvalidArgumentError(library.Label() + " is not a renderer plugin");
  if (vt->build_map == nullptr)
    return UnimplementedError(library.Label() + " does not provide build_map");
  if (request.map_dir.empty()) return InvalidArgumentError("build_map: map_dir is empty");

  ProgressContext ctx;
  ctx.fn = &request.progress;
  nv_build_request req{};
  req.map_dir = request.map_dir.c_str();
  req.dataset_dir = request.dataset_dir.empty() ? nullptr : request.dataset_dir.c_str();
  req.config_yaml = request.config_yaml.c_str();
  req.progress = request.progress ? &ProgressTrampoline : nullptr;
  req.progress_user = request.progress ? &ctx : nullptr;
  const char* metrics = nullptr;
  const int rc = vt->build_map(&req, &metrics);
  if (rc != NV_OK) {
    std::string msg =
        library.Label() + ": build_map failed: " + SafeMessage(vt->last_error, nullptr);
    if (!ctx.error.empty()) msg += " (the progress callback threw: " + ctx.error + ")";
    return PluginStatus(rc, msg);
  }
  return metrics ? std::string(metrics) : std::string();
}

}  // namespace nerfvins
