# renderer_keyframe: the classical baseline of the paper -> libnerfvins_renderer_keyframe.so
# The map is the keyframes themselves (transforms.json + images/, read by the SDK's
# map folder library); render() returns the stored keyframe nearest to the asked
# pose (keyframe_map.h).
add_library(nerfvins_renderer_keyframe_core STATIC keyframe_map.cc keyframe_options.cc)
set_target_properties(nerfvins_renderer_keyframe_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(nerfvins_renderer_keyframe_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_renderer_keyframe_core
  PUBLIC NerfVins::sdk opencv_core
  PRIVATE yaml-cpp opencv_imgcodecs opencv_imgproc)

nerfvins_add_plugin(renderer_keyframe SOURCES plugin.cc
  DEPS nerfvins_renderer_keyframe_core yaml-cpp opencv_imgproc)
target_include_directories(nerfvins_renderer_keyframe PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(nerfvins_renderer_keyframe PRIVATE -Wl,--exclude-libs,ALL)

nerfvins_add_test(renderer_keyframe_unit_test
  SOURCES keyframe_map_test.cc
  DEPS nerfvins_renderer_keyframe_core nlohmann_json::nlohmann_json opencv_imgcodecs)

nerfvins_add_test(renderer_keyframe_test
  SOURCES renderer_keyframe_test.cc
  DEPS NerfVins::plugin_host NerfVins::plugin_contract NerfVins::sdk
       nlohmann_json::nlohmann_json yaml-cpp opencv_imgcodecs opencv_imgproc
  LABELS integration)
if(TARGET renderer_keyframe_test)
  add_dependencies(renderer_keyframe_test nerfvins_renderer_keyframe)
endif()
