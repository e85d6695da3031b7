# descriptor_xfeat: XFeat through OpenCV DNN -> libnerfvins_descriptor_xfeat.so
# The ONNX weights are given by path in the config (key `model`); tests use
# ../shared/models/xfeat/xfeat.onnx and skip loudly without it.
add_library(nerfvins_descriptor_xfeat_core STATIC xfeat_decode.cc xfeat_extractor.cc)
set_target_properties(nerfvins_descriptor_xfeat_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(nerfvins_descriptor_xfeat_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_descriptor_xfeat_core
  PUBLIC NerfVins::sdk opencv_core opencv_dnn
  PRIVATE opencv_imgproc yaml-cpp)

nerfvins_add_plugin(descriptor_xfeat SOURCES plugin.cc DEPS nerfvins_descriptor_xfeat_core)
target_include_directories(nerfvins_descriptor_xfeat PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(nerfvins_descriptor_xfeat PRIVATE -Wl,--exclude-libs,ALL)

# Decoding math on synthetic tensors (no model needed).
nerfvins_add_test(descriptor_xfeat_decode_test
  SOURCES xfeat_decode_test.cc
  DEPS nerfvins_descriptor_xfeat_core opencv_imgproc)

# The real network on real EuRoC frames, through the plugin host + contract kit.
nerfvins_add_test(descriptor_xfeat_plugin_test
  SOURCES xfeat_plugin_test.cc
  DEPS NerfVins::plugin_host NerfVins::plugin_contract NerfVins::matcher
       nerfvins_descriptor_xfeat_core opencv_imgproc opencv_imgcodecs
  LABELS integration
  TIMEOUT 900)
if(TARGET descriptor_xfeat_plugin_test)
  add_dependencies(descriptor_xfeat_plugin_test nerfvins_descriptor_xfeat)
endif()

nerfvins_add_bench(bench_descriptor_xfeat
  SOURCES bench_xfeat.cc
  DEPS nerfvins_descriptor_xfeat_core NerfVins::testkit opencv_imgcodecs)
