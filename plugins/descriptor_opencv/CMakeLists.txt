# descriptor_opencv: OpenCV detectors + descriptors as five plugins,
#   libnerfvins_descriptor_{orb,akaze,brisk,kaze,sift}.so
# built from one source (plugin.cc, compiled per name with
# NERFVINS_CV_ALGORITHM=<name>) over a shared static core. Each plugin reports
# its own name and runs its own algorithm; the config keys are in README.md.
#
# The core is a static library with hidden visibility, so the plugins export
# only their entry point (--exclude-libs keeps the static libraries' symbols
# hidden) and the unit tests link the same code.
add_library(nerfvins_descriptor_opencv_core STATIC opencv_features.cc)
set_target_properties(nerfvins_descriptor_opencv_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(nerfvins_descriptor_opencv_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_descriptor_opencv_core
  PUBLIC NerfVins::sdk opencv_core opencv_features2d
  PRIVATE yaml-cpp)

set(NERFVINS_OPENCV_DESCRIPTORS orb akaze brisk kaze sift)
set(_cv_plugin_targets)
foreach(_name ${NERFVINS_OPENCV_DESCRIPTORS})
  nerfvins_add_plugin(descriptor_${_name} SOURCES plugin.cc
    DEPS nerfvins_descriptor_opencv_core opencv_imgproc)
  target_include_directories(nerfvins_descriptor_${_name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(nerfvins_descriptor_${_name} PRIVATE NERFVINS_CV_ALGORITHM="${_name}")
  target_link_options(nerfvins_descriptor_${_name} PRIVATE -Wl,--exclude-libs,ALL)
  list(APPEND _cv_plugin_targets nerfvins_descriptor_${_name})
endforeach()
add_custom_target(nerfvins_descriptor_opencv_plugins)
add_dependencies(nerfvins_descriptor_opencv_plugins ${_cv_plugin_targets})

nerfvins_add_test(descriptor_opencv_unit_test
  SOURCES opencv_features_test.cc
  DEPS nerfvins_descriptor_opencv_core opencv_imgproc opencv_imgcodecs)

# Loads the five .so files: the ABI contract kit, the plugin host adapter, and
# matching on a real EuRoC frame (../shared).
nerfvins_add_test(descriptor_opencv_plugin_test
  SOURCES descriptor_opencv_plugin_test.cc
  DEPS NerfVins::plugin_host NerfVins::plugin_contract NerfVins::matcher opencv_imgproc
       opencv_imgcodecs
  LABELS integration)
if(TARGET descriptor_opencv_plugin_test)
  add_dependencies(descriptor_opencv_plugin_test nerfvins_descriptor_opencv_plugins)
endif()
