// C++ helpers for implementing the NeRF-VINS plugin C ABI (plugin_abi.h).
//
// Header-only, C++17, no dependencies beyond the standard library. Everything
// lives in namespace nerfvins::sdk. (Plugins written with the SDK's C++ core
// add nerfvins/sdk/abi_conversions.h: Status -> sdk::Error, nv_camera ->
// Camera, nv_pose -> SE3d; and nerfvins/sdk/map_folder.h to read map folders.)
// What a plugin needs:
//
//   * sdk::Error / sdk::Fail(code, message): throw from plugin code; the guard
//     turns it into the nv_status + message the host sees.
//   * sdk::ErrorStore: the "last error" of one instance; sdk::ThreadErrors():
//     the thread-local store behind last_error(NULL) (create, build_map).
//   * sdk::Guard(store, fn): runs fn, catches every exception and returns an
//     nv_status. fn may return void (success) or nv_status.
//   * sdk::InstanceBase + sdk::Create / sdk::Call / sdk::Destroy /
//     sdk::LastError: the boilerplate of every vtable function;
//     sdk::CreateConfigured / sdk::Reconfigure: create + configure from one
//     "apply the config" function.
//   * sdk::FillPluginInfo: writes the entry-point struct without writing past
//     the host's struct_size; sdk::RendererPluginInfo / DescriptorPluginInfo
//     make that struct; NV_PLUGIN_DEFINE_ENTRY_V1(info) defines the entry
//     point with it.
//   * sdk::SetBuildMetrics: the metrics text build_map returns.
//   * Checks and conversions of the ABI value types (camera, pose, image,
//     mask, keypoints).
//
// A minimal renderer vtable function then reads:
//
//   struct MyRenderer : nerfvins::sdk::InstanceBase { ... };
//   nv_status Render(void* h, const nv_pose* pose, const nv_camera* cam,
//                    nv_render_result* out) {
//     return nerfvins::sdk::Call<MyRenderer>(h, [&](MyRenderer& self) {
//       nerfvins::sdk::CheckNotNull(out, "out");
//       const nv_camera& camera = nerfvins::sdk::CheckCamera(cam, "camera");
//       ...  // throw sdk::Error (or any exception) on failure
//     });
//   }
//
// Exceptions never leave the helpers: Guard catches everything, and the
// helpers that do not take a lambda are noexcept.
#ifndef NERFVINS_PLUGIN_HELPERS_HPP_
#define NERFVINS_PLUGIN_HELPERS_HPP_

#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "nerfvins/plugin_abi.h"

namespace nerfvins {
namespace sdk {

// --------------------------------------------------------------------------
// Status names
// --------------------------------------------------------------------------

/// The gRPC spelling of a status code ("INVALID_ARGUMENT"), "UNKNOWN" otherwise.
inline const char* StatusName(int code) noexcept {
  switch (code) {
    case NV_OK:
      return "OK";
    case NV_ERR_CANCELLED:
      return "CANCELLED";
    case NV_ERR_INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case NV_ERR_NOT_FOUND:
      return "NOT_FOUND";
    case NV_ERR_RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case NV_ERR_FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case NV_ERR_OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case NV_ERR_UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case NV_ERR_INTERNAL:
      return "INTERNAL";
    case NV_ERR_DATA_LOSS:
      return "DATA_LOSS";
    default:
      return "UNKNOWN";
  }
}

/// "renderer" | "descriptor" | "unknown".
inline const char* KindName(int32_t kind) noexcept {
  switch (kind) {
    case NV_KIND_RENDERER:
      return "renderer";
    case NV_KIND_DESCRIPTOR:
      return "descriptor";
    default:
      return "unknown";
  }
}

// --------------------------------------------------------------------------
// Errors
// --------------------------------------------------------------------------

/// The exception plugin code throws to report a failure with a status code.
/// Guard() converts it to (code, what()).
class Error : public std::runtime_error {
 public:
  Error(nv_status code, const std::string& message)
      : std::runtime_error(message), code_(code == NV_OK ? NV_ERR_INTERNAL : code) {}
  nv_status code() const noexcept { return code_; }

 private:
  nv_status code_;
};

/// Throws sdk::Error(code, message).
[[noreturn]] inline void Fail(nv_status code, const std::string& message) {
  throw Error(code, message);
}

/// Throws sdk::Error(code, message) unless `condition` holds.
inline void Check(bool condition, nv_status code, const char* message) {
  if (!condition) throw Error(code, message);
}
inline void Check(bool condition, nv_status code, const std::string& message) {
  if (!condition) throw Error(code, message);
}

/// Throws INVALID_ARGUMENT "<what> is NULL" for a null pointer.
template <typename T>
inline T* CheckNotNull(T* pointer, const char* what) {
  if (pointer == nullptr) throw Error(NV_ERR_INVALID_ARGUMENT, std::string(what) + " is NULL");
  return pointer;
}

/// The last error of one instance (or of one thread). c_str() is never NULL
/// and stays valid until the next Set/Clear. Never throws: if the message
/// cannot be stored (out of memory), a fixed message is returned instead.
class ErrorStore {
 public:
  void Set(nv_status code, const char* message) noexcept {
    code_ = code;
    out_of_memory_ = false;
    try {
      message_.assign(message != nullptr ? message : "");
      if (message_.empty()) message_.assign(StatusName(code));
    } catch (...) {
      out_of_memory_ = true;
    }
  }
  void Set(nv_status code, const std::string& message) noexcept { Set(code, message.c_str()); }
  void Clear() noexcept {
    code_ = NV_OK;
    out_of_memory_ = false;
    message_.clear();  // keeps capacity, cannot throw
  }
  nv_status code() const noexcept { return code_; }
  const char* c_str() const noexcept {
    return out_of_memory_ ? "out of memory while storing an error message" : message_.c_str();
  }

 private:
  std::string message_;
  nv_status code_ = NV_OK;
  bool out_of_memory_ = false;
};

/// The thread-local store behind last_error(NULL). Each plugin library has its
/// own (the helpers are compiled into the plugin with hidden visibility).
inline ErrorStore& ThreadErrors() noexcept {
  thread_local ErrorStore store;
  return store;
}

namespace detail {
template <typename Fn>
inline nv_status InvokeAsStatus(Fn& fn) {
  if constexpr (std::is_void_v<decltype(fn())>) {
    fn();
    return NV_OK;
  } else {
    static_assert(std::is_convertible_v<decltype(fn()), nv_status>,
                  "the function given to Guard must return void or nv_status");
    return static_cast<nv_status>(fn());
  }
}
}  // namespace detail

/// Runs fn() and returns its status, converting every exception:
///   sdk::Error          -> its code, what()
///   std::bad_alloc      -> NV_ERR_RESOURCE_EXHAUSTED
///   std::invalid_argument -> NV_ERR_INVALID_ARGUMENT
///   std::out_of_range   -> NV_ERR_OUT_OF_RANGE
///   other std::exception -> NV_ERR_INTERNAL, what()
///   anything else       -> NV_ERR_INTERNAL
/// The store is cleared first and holds the message when the result is not
/// NV_OK (a non-OK return without a message stores the code's name).
template <typename Fn>
inline nv_status Guard(ErrorStore& store, Fn&& fn) noexcept {
  store.Clear();
  try {
    const nv_status status = detail::InvokeAsStatus(fn);
    if (status != NV_OK && store.code() == NV_OK) store.Set(status, StatusName(status));
    return status;
  } catch (const Error& e) {
    store.Set(e.code(), e.what());
    return e.code();
  } catch (const std::bad_alloc&) {
    store.Set(NV_ERR_RESOURCE_EXHAUSTED, "out of memory");
    return NV_ERR_RESOURCE_EXHAUSTED;
  } catch (const std::invalid_argument& e) {
    store.Set(NV_ERR_INVALID_ARGUMENT, e.what());
    return NV_ERR_INVALID_ARGUMENT;
  } catch (const std::out_of_range& e) {
    store.Set(NV_ERR_OUT_OF_RANGE, e.what());
    return NV_ERR_OUT_OF_RANGE;
  } catch (const std::exception& e) {
    store.Set(NV_ERR_INTERNAL, std::string("internal error: ") + e.what());
    return NV_ERR_INTERNAL;
  } catch (...) {
    store.Set(NV_ERR_INTERNAL, "internal error: unknown exception");
    return NV_ERR_INTERNAL;
  }
}

// --------------------------------------------------------------------------
// Instances
// --------------------------------------------------------------------------

/// Base of a plugin instance: the handle the host holds points at one of
/// these. Derive your instance from it.
struct InstanceBase {
  virtual ~InstanceBase() = default;
  ErrorStore error;  ///< what last_error(handle) returns
};

/// Implements create(): clears the thread store, checks out_handle, sets
/// *out_handle = NULL, then calls make() (returning std::unique_ptr<T>) and
/// hands the instance over. Errors go to the thread-local store.
template <typename T, typename Make>
inline nv_status Create(void** out_handle, Make&& make) noexcept {
  static_assert(std::is_base_of_v<InstanceBase, T>, "T must derive from sdk::InstanceBase");
  return Guard(ThreadErrors(), [&]() {
    CheckNotNull(out_handle, "out_handle");
    *out_handle = nullptr;
    std::unique_ptr<T> instance = make();
    Check(instance != nullptr, NV_ERR_INTERNAL, "create produced no instance");
    *out_handle = static_cast<InstanceBase*>(instance.release());
  });
}

/// Implements a call on a handle: a NULL handle is INVALID_ARGUMENT (reported
/// through the thread store); otherwise fn(T&) runs under Guard with the
/// instance's store.
template <typename T, typename Fn>
inline nv_status Call(void* handle, Fn&& fn) noexcept {
  static_assert(std::is_base_of_v<InstanceBase, T>, "T must derive from sdk::InstanceBase");
  if (handle == nullptr) {
    ThreadErrors().Set(NV_ERR_INVALID_ARGUMENT, "handle is NULL");
    return NV_ERR_INVALID_ARGUMENT;
  }
  T& self = static_cast<T&>(*static_cast<InstanceBase*>(handle));
  return Guard(self.error, [&]() { return fn(self); });
}

/// Implements destroy(): NULL is a no-op; destructors must not throw.
inline void Destroy(void* handle) noexcept { delete static_cast<InstanceBase*>(handle); }

/// Implements last_error(): the instance's message, or the thread's for NULL.
/// Never returns NULL.
inline const char* LastError(void* handle) noexcept {
  if (handle == nullptr) return ThreadErrors().c_str();
  return static_cast<InstanceBase*>(handle)->error.c_str();
}

/// Implements a handle-less call (build_map): Guard on the thread store.
template <typename Fn>
inline nv_status CallStatic(Fn&& fn) noexcept {
  return Guard(ThreadErrors(), std::forward<Fn>(fn));
}

/// create() and configure() of an instance type T (default-constructible) that
/// a config document is applied to by one function,
/// `void Apply(T& self, const char* config_yaml)`, which throws on a bad
/// config and changes nothing then (all or nothing). The vtable then reads
///   {sdk::CreateConfigured<Mine, ApplyConfig>, sdk::Destroy,
///    sdk::Reconfigure<Mine, ApplyConfig>, ...}
template <typename T, void (*Apply)(T&, const char*)>
inline nv_status CreateConfigured(const char* config_yaml, void** out_handle) noexcept {
  return Create<T>(out_handle, [&] {
    auto self = std::make_unique<T>();
    Apply(*self, config_yaml);
    return self;
  });
}
template <typename T, void (*Apply)(T&, const char*)>
inline nv_status Reconfigure(void* handle, const char* config_yaml) noexcept {
  return Call<T>(handle, [&](T& self) { Apply(self, config_yaml); });
}

// --------------------------------------------------------------------------
// The entry point
// --------------------------------------------------------------------------

/// Copies `info` (abi version, kind, name, vtables...) into the host's struct,
/// writing at most out->struct_size bytes and leaving out->struct_size as the
/// host set it. Returns 0 on success, non-zero if `out` is NULL or too small
/// to hold even the version fields. Use it as the whole body of the entry
/// point:  return nerfvins::sdk::FillPluginInfo(out, kInfo);
inline int FillPluginInfo(nv_plugin_v1* out, const nv_plugin_v1& info) noexcept {
  if (out == nullptr) return 1;
  const size_t host_size = out->struct_size;
  const size_t header = offsetof(nv_plugin_v1, abi_minor) + sizeof(uint32_t);
  if (host_size < header) return 2;
  const size_t n = host_size < sizeof(nv_plugin_v1) ? host_size : sizeof(nv_plugin_v1);
  const uint32_t keep = out->struct_size;
  std::memcpy(static_cast<void*>(out), &info, n);
  out->struct_size = keep;
  return 0;
}

/// The entry-point struct of a renderer plugin: this header's ABI version,
/// kind renderer, and the given name, version, description and vtable (all in
/// static storage). The whole entry point then reads
///   return sdk::FillPluginInfo(out, sdk::RendererPluginInfo(kName, kVersion, kAbout, &kVtable));
inline nv_plugin_v1 RendererPluginInfo(const char* name, const char* version,
                                       const char* description,
                                       const nv_renderer_vtable_v1* vtable) noexcept {
  nv_plugin_v1 info{};
  info.struct_size = sizeof(info);
  info.abi_major = NV_ABI_MAJOR;
  info.abi_minor = NV_ABI_MINOR;
  info.kind = NV_KIND_RENDERER;
  info.name = name;
  info.version = version;
  info.description = description;
  info.renderer = vtable;
  info.descriptor = nullptr;
  return info;
}

/// The same for a descriptor plugin.
inline nv_plugin_v1 DescriptorPluginInfo(const char* name, const char* version,
                                         const char* description,
                                         const nv_descriptor_vtable_v1* vtable) noexcept {
  nv_plugin_v1 info = RendererPluginInfo(name, version, description, nullptr);
  info.kind = NV_KIND_DESCRIPTOR;
  info.descriptor = vtable;
  return info;
}

/// build_map's metrics: copies `yaml` into a thread-local buffer of the plugin
/// and points *out_metrics_yaml at it (the ABI: valid until the next build_map
/// on this thread). out_metrics_yaml may be NULL (nothing is stored).
inline void SetBuildMetrics(const std::string& yaml, const char** out_metrics_yaml) {
  thread_local std::string metrics;
  if (out_metrics_yaml == nullptr) return;
  metrics = yaml;
  *out_metrics_yaml = metrics.c_str();
}

// --------------------------------------------------------------------------
// Checks and conversions of the ABI value types
// --------------------------------------------------------------------------

/// Largest image side the helpers accept (guards against absurd allocations).
constexpr int32_t kMaxImageSide = 16384;

/// Bytes per pixel of an nv_pixel_format, 0 if unknown.
inline int BytesPerPixel(int32_t format) noexcept {
  return format == NV_PIXEL_GRAY8 ? 1 : format == NV_PIXEL_RGB8 ? 3 : 0;
}

/// "none" | "radtan" | "equidistant" | "unknown".
inline const char* DistortionName(int32_t model) noexcept {
  switch (model) {
    case NV_DISTORTION_NONE:
      return "none";
    case NV_DISTORTION_RADTAN:
      return "radtan";
    case NV_DISTORTION_EQUIDISTANT:
      return "equidistant";
    default:
      return "unknown";
  }
}

/// Validates a camera: 1 <= width, height <= kMaxImageSide; fx, fy finite and
/// > 0; cx, cy and the distortion finite; a known distortion model. Throws
/// INVALID_ARGUMENT naming the field ("camera.fx must be > 0, got -1").
inline const nv_camera& CheckCamera(const nv_camera* camera, const char* what = "camera") {
  CheckNotNull(camera, what);
  const std::string w(what);
  auto bad = [&](const std::string& field, const std::string& rule, double value) {
    Fail(NV_ERR_INVALID_ARGUMENT,
         w + "." + field + " must be " + rule + ", got " + std::to_string(value));
  };
  if (camera->width < 1 || camera->width > kMaxImageSide)
    bad("width", "in [1, " + std::to_string(kMaxImageSide) + "]", camera->width);
  if (camera->height < 1 || camera->height > kMaxImageSide)
    bad("height", "in [1, " + std::to_string(kMaxImageSide) + "]", camera->height);
  if (!(std::isfinite(camera->fx) && camera->fx > 0)) bad("fx", "finite and > 0", camera->fx);
  if (!(std::isfinite(camera->fy) && camera->fy > 0)) bad("fy", "finite and > 0", camera->fy);
  if (!std::isfinite(camera->cx)) bad("cx", "finite", camera->cx);
  if (!std::isfinite(camera->cy)) bad("cy", "finite", camera->cy);
  if (camera->distortion_model != NV_DISTORTION_NONE &&
      camera->distortion_model != NV_DISTORTION_RADTAN &&
      camera->distortion_model != NV_DISTORTION_EQUIDISTANT)
    bad("distortion_model", "0 (none), 1 (radtan) or 2 (equidistant)", camera->distortion_model);
  for (int i = 0; i < 4; ++i)
    if (!std::isfinite(camera->distortion[i]))
      bad("distortion[" + std::to_string(i) + "]", "finite", camera->distortion[i]);
  return *camera;
}

/// A pose as a row-major rotation matrix + translation (T maps the pose's
/// child frame to its parent: p_parent = R p_child + t).
struct PoseMatrix {
  double R[9];
  double t[3];
};

/// Validates a pose (finite, quaternion norm within 1e-3 of 1) and returns it
/// with the quaternion normalized. Throws INVALID_ARGUMENT naming the field.
inline nv_pose CheckPose(const nv_pose* pose, const char* what = "pose") {
  CheckNotNull(pose, what);
  const double v[7] = {pose->qx, pose->qy, pose->qz, pose->qw, pose->tx, pose->ty, pose->tz};
  for (double x : v)
    if (!std::isfinite(x))
      Fail(NV_ERR_INVALID_ARGUMENT, std::string(what) + " has a non-finite value");
  const double n = std::sqrt(pose->qx * pose->qx + pose->qy * pose->qy + pose->qz * pose->qz +
                             pose->qw * pose->qw);
  if (std::abs(n - 1.0) > 1e-3)
    Fail(NV_ERR_INVALID_ARGUMENT,
         std::string(what) + " quaternion is not unit length (norm " + std::to_string(n) + ")");
  nv_pose out = *pose;
  out.qx /= n;
  out.qy /= n;
  out.qz /= n;
  out.qw /= n;
  return out;
}

/// Rotation matrix of a (unit) Hamilton quaternion, row-major.
inline PoseMatrix ToMatrix(const nv_pose& p) noexcept {
  const double x = p.qx, y = p.qy, z = p.qz, w = p.qw;
  PoseMatrix m;
  m.R[0] = 1 - 2 * (y * y + z * z);
  m.R[1] = 2 * (x * y - z * w);
  m.R[2] = 2 * (x * z + y * w);
  m.R[3] = 2 * (x * y + z * w);
  m.R[4] = 1 - 2 * (x * x + z * z);
  m.R[5] = 2 * (y * z - x * w);
  m.R[6] = 2 * (x * z - y * w);
  m.R[7] = 2 * (y * z + x * w);
  m.R[8] = 1 - 2 * (x * x + y * y);
  m.t[0] = p.tx;
  m.t[1] = p.ty;
  m.t[2] = p.tz;
  return m;
}

/// Validates an image view: data non-NULL, 1 <= width, height <= kMaxImageSide,
/// a known format, stride >= width * bytes per pixel. `allowed_formats` is a
/// bit mask of (1 << NV_PIXEL_*) values (default: gray and RGB).
inline const nv_image& CheckImage(const nv_image* image, const char* what = "image",
                                  unsigned allowed_formats = (1u << NV_PIXEL_GRAY8) |
                                                             (1u << NV_PIXEL_RGB8)) {
  CheckNotNull(image, what);
  const std::string w(what);
  if (image->data == nullptr) Fail(NV_ERR_INVALID_ARGUMENT, w + ".data is NULL");
  if (image->width < 1 || image->width > kMaxImageSide || image->height < 1 ||
      image->height > kMaxImageSide)
    Fail(NV_ERR_INVALID_ARGUMENT, w + " size " + std::to_string(image->width) + "x" +
                                      std::to_string(image->height) + " is out of range");
  const int bpp = BytesPerPixel(image->format);
  if (bpp == 0 || image->format < 0 || image->format > 31 ||
      (allowed_formats & (1u << image->format)) == 0)
    Fail(NV_ERR_INVALID_ARGUMENT,
         w + ".format " + std::to_string(image->format) + " is not an accepted pixel format");
  if (image->stride < image->width * bpp)
    Fail(NV_ERR_INVALID_ARGUMENT, w + ".stride " + std::to_string(image->stride) +
                                      " is smaller than width * " + std::to_string(bpp));
  return *image;
}

/// Validates detect_describe's optional mask: NULL (no mask), or a GRAY8
/// image of the size of `image`. Returns `mask`. Throws INVALID_ARGUMENT
/// ("mask is 10x10, the image 64x48").
inline const nv_image* CheckMask(const nv_image* mask, const nv_image& image) {
  if (mask == nullptr) return nullptr;
  const nv_image& m = CheckImage(mask, "mask", 1u << NV_PIXEL_GRAY8);
  if (m.width != image.width || m.height != image.height)
    Fail(NV_ERR_INVALID_ARGUMENT,
         "mask is " + std::to_string(m.width) + "x" + std::to_string(m.height) + ", the image " +
             std::to_string(image.width) + "x" + std::to_string(image.height));
  return mask;
}

/// Copies keypoints of any type with the fields of cv::KeyPoint (pt.x, pt.y,
/// size, angle, response, octave) into the instance's nv_keypoint buffer.
template <typename KeyPoint>
inline void ToNvKeypoints(const std::vector<KeyPoint>& keypoints, std::vector<nv_keypoint>* out) {
  out->resize(keypoints.size());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    const KeyPoint& k = keypoints[i];
    (*out)[i] = nv_keypoint{static_cast<float>(k.pt.x),     static_cast<float>(k.pt.y),
                            static_cast<float>(k.size),     static_cast<float>(k.angle),
                            static_cast<float>(k.response), static_cast<int32_t>(k.octave)};
  }
}

// --------------------------------------------------------------------------
// Progress
// --------------------------------------------------------------------------

/// Wraps an nv_progress_fn (which may be NULL).
class Progress {
 public:
  Progress(nv_progress_fn fn, void* user) noexcept : fn_(fn), user_(user) {}
  /// Reports progress; returns false if the host asked to cancel.
  bool Report(double fraction, const std::string& message) const {
    if (fn_ == nullptr) return true;
    fraction = fraction < 0 ? 0 : fraction > 1 ? 1 : fraction;
    return fn_(user_, fraction, message.c_str()) == 0;
  }
  /// Reports progress and throws CANCELLED if the host asked to cancel.
  void ReportOrThrow(double fraction, const std::string& message) const {
    if (!Report(fraction, message)) Fail(NV_ERR_CANCELLED, "cancelled by the host at: " + message);
  }

 private:
  nv_progress_fn fn_;
  void* user_;
};

}  // namespace sdk
}  // namespace nerfvins

/// Defines the plugin's one exported symbol, nerfvins_plugin_v1, from an
/// nv_plugin_v1 value, at namespace scope (not inside an unnamed namespace):
///   NV_PLUGIN_DEFINE_ENTRY_V1(
///       nerfvins::sdk::RendererPluginInfo(kName, kVersion, kDescription, &kVtable))
/// expands to
///   extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) {
///     return nerfvins::sdk::FillPluginInfo(out, <info>);
///   }
#define NV_PLUGIN_DEFINE_ENTRY_V1(info)                                   \
  extern "C" NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out) { \
    return ::nerfvins::sdk::FillPluginInfo(out, (info));                  \
  }

#endif  // NERFVINS_PLUGIN_HELPERS_HPP_
