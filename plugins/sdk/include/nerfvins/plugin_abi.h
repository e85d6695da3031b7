/*
 * NeRF-VINS plugin ABI, major version 1.
 *
 * This is the only header a plugin must compile against. It is plain C: no
 * C++ types, no exceptions and no allocator crosses the boundary. A plugin is
 * a shared library that exports one entry point per ABI major version:
 *
 *     NV_PLUGIN_EXPORT int nerfvins_plugin_v1(nv_plugin_v1* out);
 *
 * The host zero-fills `out`, sets `out->struct_size = sizeof(nv_plugin_v1)` as
 * the host knows it, and calls the entry point. The plugin fills the struct
 * (never writing past the host's struct_size) and returns NV_OK. The host then
 * checks abi_major == NV_ABI_MAJOR and abi_minor >= the minor the host needs.
 *
 * Rules of the contract (tests/testkit has a contract test kit):
 *  - Every function returns an nv_status; on failure the message is available
 *    from last_error(handle) until the next call on that handle. Errors that
 *    happen before a handle exists (create) are reported through
 *    last_error(NULL), which is thread-local to the calling thread.
 *  - Output buffers are owned by the plugin instance and stay valid until the
 *    next call on the same instance or destroy().
 *  - One instance is used by one thread at a time; distinct instances may be
 *    used concurrently from different threads.
 *  - Plugins catch all their own exceptions.
 *
 * Frames (see docs/ARCHITECTURE.md): poses are T_map_render, the pose of the
 * render camera in the map frame, camera axes as OpenCV (x right, y down,
 * z forward). Quaternions are Hamilton, spelled x, y, z, w.
 *
 * Versioning: adding fields at the end of a struct or vtable bumps the minor
 * version; the host reads a field only when struct_size covers it. Anything
 * else bumps the major and adds a new entry point (nerfvins_plugin_v2).
 */
#ifndef NERFVINS_PLUGIN_ABI_H_
#define NERFVINS_PLUGIN_ABI_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define NV_ABI_MAJOR 1
#define NV_ABI_MINOR 0

#if defined(_WIN32)
#define NV_PLUGIN_EXPORT __declspec(dllexport)
#else
#define NV_PLUGIN_EXPORT __attribute__((visibility("default")))
#endif

/* Name of the v1 entry point symbol. */
#define NV_PLUGIN_ENTRY_V1 "nerfvins_plugin_v1"

/* Status codes (a subset of the gRPC canonical codes, same numbers). */
typedef enum nv_status {
  NV_OK = 0,
  NV_ERR_CANCELLED = 1, /* e.g. build_map stopped by its progress callback */
  NV_ERR_INVALID_ARGUMENT = 3,
  NV_ERR_NOT_FOUND = 5,
  NV_ERR_RESOURCE_EXHAUSTED = 8,
  NV_ERR_FAILED_PRECONDITION = 9,
  NV_ERR_OUT_OF_RANGE = 11,
  NV_ERR_UNIMPLEMENTED = 12,
  NV_ERR_INTERNAL = 13,
  NV_ERR_DATA_LOSS = 15
} nv_status;

typedef enum nv_plugin_kind { NV_KIND_RENDERER = 1, NV_KIND_DESCRIPTOR = 2 } nv_plugin_kind;

/* ------------------------------------------------------------------------ */
/* Shared value types                                                        */
/* ------------------------------------------------------------------------ */

typedef enum nv_distortion_model {
  NV_DISTORTION_NONE = 0,       /* ideal pinhole                           */
  NV_DISTORTION_RADTAN = 1,     /* k1 k2 p1 p2 (OpenCV / Kalibr radtan)     */
  NV_DISTORTION_EQUIDISTANT = 2 /* k1 k2 k3 k4 (Kalibr equi, OpenCV fisheye)*/
} nv_distortion_model;

/* A camera: pinhole intrinsics in pixels + distortion, and the image size.
 * Pixel (0,0) is the centre of the top-left pixel. */
typedef struct nv_camera {
  int32_t width;
  int32_t height;
  double fx, fy, cx, cy;
  int32_t distortion_model; /* nv_distortion_model */
  double distortion[4];
} nv_camera;

/* A rigid pose: Hamilton unit quaternion (x, y, z, w) and translation. */
typedef struct nv_pose {
  double qx, qy, qz, qw;
  double tx, ty, tz;
} nv_pose;

typedef enum nv_pixel_format {
  NV_PIXEL_GRAY8 = 1, /* 1 byte per pixel                    */
  NV_PIXEL_RGB8 = 2   /* 3 bytes per pixel, R G B order       */
} nv_pixel_format;

/* A view of an 8-bit image; stride is in bytes between rows. */
typedef struct nv_image {
  int32_t width;
  int32_t height;
  int32_t stride;
  int32_t format; /* nv_pixel_format */
  const uint8_t* data;
} nv_image;

/* Progress callback for long operations: fraction in [0,1] and a one-line
 * message. Return non-zero to request cancellation. May be NULL. */
typedef int (*nv_progress_fn)(void* user, double fraction, const char* message);

/* ------------------------------------------------------------------------ */
/* Renderer                                                                  */
/* ------------------------------------------------------------------------ */

/* What the renderer returns. All pointers are owned by the instance. */
typedef struct nv_render_result {
  int32_t width;
  int32_t height;
  const uint8_t* rgb;     /* width*height*3 bytes, RGB, row-major, tightly packed */
  const float* depth;     /* width*height z-depth along the camera axis in map
                             metres; 0 or NaN where unknown; NULL if no depth.   */
  nv_pose T_map_rendered; /* the pose actually rendered (the keyframe baseline
                             returns its keyframe's pose, not the asked one) */
  nv_camera camera;       /* the intrinsics the image was rendered with       */
} nv_render_result;

/* Input of build_map: the folder written by `nerfvins-map build`, holding
 * transforms.json + keyframe images (+ whatever the dataset brings, e.g. a
 * mesh scene folder for renderer_mesh). */
typedef struct nv_build_request {
  const char* map_dir;     /* in/out: the plugin writes its model file here */
  const char* dataset_dir; /* the mapping dataset (may be NULL)             */
  const char* config_yaml; /* plugin-specific options (may be empty)        */
  nv_progress_fn progress; /* may be NULL                                   */
  void* progress_user;
} nv_build_request;

typedef struct nv_renderer_vtable_v1 {
  /* Create an instance configured from a YAML document (may be ""). */
  nv_status (*create)(const char* config_yaml, void** out_handle);
  void (*destroy)(void* handle);
  /* Reconfigure an existing instance (options such as quality presets). */
  nv_status (*configure)(void* handle, const char* config_yaml);
  /* Load a map folder (map.yaml, the model file, keyframes). */
  nv_status (*load_map)(void* handle, const char* map_dir);
  /* Render the map at T_map_render with the given camera. */
  nv_status (*render)(void* handle, const nv_pose* T_map_render, const nv_camera* camera,
                      nv_render_result* out);
  /* Train / prepare the renderer's model for a map folder. Optional (NULL).
   * On success *out_metrics_yaml may point at a YAML mapping (owned by the
   * plugin, valid until the next call) that the host merges into map.yaml. */
  nv_status (*build_map)(const nv_build_request* request, const char** out_metrics_yaml);
  /* Message of the last failure on this handle (or, for handle NULL, of the
   * last failed create/build_map on this thread). Never NULL. */
  const char* (*last_error)(void* handle);
} nv_renderer_vtable_v1;

/* ------------------------------------------------------------------------ */
/* Descriptor                                                                */
/* ------------------------------------------------------------------------ */

typedef enum nv_norm_type {
  NV_NORM_HAMMING = 1, /* binary descriptors, uint8 rows              */
  NV_NORM_L2 = 2       /* float descriptors, float32 rows             */
} nv_norm_type;

typedef enum nv_descriptor_type { NV_DESC_U8 = 1, NV_DESC_F32 = 2 } nv_descriptor_type;

typedef struct nv_keypoint {
  float x, y;     /* pixel coordinates in the input image           */
  float size;     /* diameter of the meaningful neighbourhood, px    */
  float angle;    /* degrees in [0,360), or -1 if not applicable     */
  float response; /* detector strength, larger is stronger           */
  int32_t octave; /* pyramid octave                                   */
} nv_keypoint;

typedef struct nv_features {
  int32_t count;
  const nv_keypoint* keypoints; /* count entries                              */
  int32_t descriptor_size;      /* bytes (U8) or floats (F32) per descriptor    */
  int32_t descriptor_type;      /* nv_descriptor_type                           */
  int32_t norm_type;            /* nv_norm_type                                 */
  const void* descriptors;      /* count * descriptor_size elements, row-major  */
} nv_features;

typedef struct nv_descriptor_vtable_v1 {
  nv_status (*create)(const char* config_yaml, void** out_handle);
  void (*destroy)(void* handle);
  nv_status (*configure)(void* handle, const char* config_yaml);
  /* Detect and describe. `mask` may be NULL (GRAY8, non-zero = allowed).
   * max_features <= 0 means the configured default. */
  nv_status (*detect_describe)(void* handle, const nv_image* image, const nv_image* mask,
                               int32_t max_features, nv_features* out);
  const char* (*last_error)(void* handle);
} nv_descriptor_vtable_v1;

/* ------------------------------------------------------------------------ */
/* The struct the entry point fills                                          */
/* ------------------------------------------------------------------------ */

typedef struct nv_plugin_v1 {
  uint32_t struct_size; /* set by the host to sizeof(nv_plugin_v1)            */
  uint32_t abi_major;   /* plugin sets NV_ABI_MAJOR                           */
  uint32_t abi_minor;   /* plugin sets NV_ABI_MINOR                           */
  int32_t kind;         /* nv_plugin_kind                                     */
  const char* name;     /* short name used in config: "mesh", "orb", ...      */
  const char* version;  /* plugin version, e.g. "1.2.0"                       */
  const char* description;
  /* Exactly one of these is non-NULL, matching `kind`. Static storage. */
  const nv_renderer_vtable_v1* renderer;
  const nv_descriptor_vtable_v1* descriptor;
} nv_plugin_v1;

typedef int (*nv_plugin_entry_v1_fn)(nv_plugin_v1* out);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* NERFVINS_PLUGIN_ABI_H_ */
