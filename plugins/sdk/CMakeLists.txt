# The plugin SDK, the bottom layer of the whole project:
#   nerfvins/plugin_abi.h       the C ABI every plugin implements (no C++ crosses it)
#   nerfvins/plugin_helpers.hpp header-only C++ helpers for plugin authors
#   nerfvins/sdk/*.h            a small C++ library (static, PIC) that plugins, the server
#                               and the tools share: Status/Result, YamlReader, SO(3)/SE(3)/
#                               Sim(3), camera models. It depends on Eigen and yaml-cpp only.
add_library(nerfvins_sdk STATIC
  src/status.cc
  src/yaml_reader.cc
  src/lie.cc
  src/camera.cc)
add_library(NerfVins::sdk ALIAS nerfvins_sdk)
target_include_directories(nerfvins_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(nerfvins_sdk PUBLIC Threads::Threads yaml-cpp Eigen3::Eigen)
install(DIRECTORY include/nerfvins DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

nerfvins_add_test(sdk_plugin_helpers_test SOURCES plugin_helpers_test.cc DEPS NerfVins::sdk Threads::Threads)
nerfvins_add_test(sdk_status_test SOURCES src/status_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_yaml_reader_test SOURCES src/yaml_reader_test.cc DEPS NerfVins::sdk)
nerfvins_add_test(sdk_lie_test SOURCES src/lie_test.cc DEPS NerfVins::sdk)
# The camera test cross-checks the models against OpenCV (projectPoints,
# fisheye::projectPoints, undistortPoints); the library itself is Eigen-only.
nerfvins_add_test(sdk_camera_test SOURCES src/camera_test.cc DEPS NerfVins::sdk opencv_calib3d)
