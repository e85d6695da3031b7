# The plugin SDK, the bottom layer of the whole project:
#   nerfvins/plugin_abi.h       the C ABI every plugin implements (no C++ crosses it)
#   nerfvins/plugin_helpers.hpp header-only C++ helpers for plugin authors
#   nerfvins/sdk/*.h            a small C++ library (static, PIC, hidden visibility) that
#                               plugins, the server and the tools share: Status/Result,
#                               YamlReader, SO(3)/SE(3)/Sim(3), camera models, the ABI
#                               conversions (abi_conversions.h), the thread pool, SHA-256 and
#                               the map folder (map_folder.h: map.yaml, transforms.json,
#                               keyframe images, the model checksum; map_images.h is
#                               header-only OpenCV). The library depends on Eigen and yaml-cpp
#                               (and, privately and header-only, nlohmann-json).
add_library(nerfvins_sdk STATIC
  src/status.cc
  src/yaml_reader.cc
  src/lie.cc
  src/camera.cc
  src/abi_conversions.cc
  src/thread_pool.cc
  src/sha256.cc
  src/map_yaml.cc
  src/transforms_json.cc
  src/map_folder.cc)
add_library(NerfVins::sdk ALIAS nerfvins_sdk)
# Hidden: a plugin that links the SDK exports only its entry point.
set_target_properties(nerfvins_sdk PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(nerfvins_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nerfvins_sdk
  PUBLIC Threads::Threads yaml-cpp Eigen3::Eigen
  # Header-only and used only inside src/transforms_json.cc: not part of the
  # installed package's interface.
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
install(DIRECTORY include/nerfvins DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

nerfvins_add_test(sdk_plugin_helpers_test SOURCES plugin_helpers_test.cc DEPS NerfVins::sdk Threads::Threads)
nerfvins_add_test(sdk_status_test SOURCES src/status_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_yaml_reader_test SOURCES src/yaml_reader_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_lie_test SOURCES src/lie_test.cc DEPS NerfVins::sdk)
# The camera test cross-checks the models against OpenCV (projectPoints,
# fisheye::projectPoints, undistortPoints); the library itself is Eigen-only.
nerfvins_add_test(sdk_camera_test SOURCES src/camera_test.cc DEPS NerfVins::sdk opencv_calib3d)
nerfvins_add_test(sdk_abi_conversions_test SOURCES src/abi_conversions_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_thread_pool_test SOURCES src/thread_pool_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_sha256_test SOURCES src/sha256_test.cc DEPS NerfVins::sdk)
# map_images.h (header-only) needs OpenCV; the test writes and reads keyframe images.
nerfvins_add_test(sdk_map_folder_test
  SOURCES src/map_folder_test.cc
  DEPS NerfVins::sdk nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
