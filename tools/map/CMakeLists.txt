# tools/map: nerfvins-map (build / render / info of prior maps, issue 4).
#   nerfvins_map   library: keyframe poses + selection, RunMapBuild / RunMapRender /
#                  RunMapInfo. The map folder itself (map.yaml, transforms.json, keyframe
#                  images, the model checksum) is the SDK's (nerfvins/sdk/map_folder.h).
#   nerfvins-map   thin CLI (CLI11) over the library
nerfvins_add_library(map
  SOURCES keyframe_selection.cc run_map.cc
  PUBLIC_DEPS NerfVins::sdk NerfVins::estimator_interfaces yaml-cpp
  PRIVATE_DEPS NerfVins::sensor NerfVins::plugin_host opencv_imgcodecs opencv_imgproc)

nerfvins_add_executable(nerfvins-map SOURCES main.cc DEPS NerfVins::map CLI11::CLI11)

# The renderer plugins the tool loads at run time (built with it).
foreach(_plugin nerfvins_renderer_keyframe nerfvins_renderer_mesh nerfvins_renderer_nerf)
  if(TARGET ${_plugin})
    add_dependencies(nerfvins-map ${_plugin})
  endif()
endforeach()

if(NOT NERFVINS_BUILD_TESTS)
  return()
endif()

# A tiny ASL dataset writer shared by the tests.
add_library(nerfvins_map_test_dataset STATIC test_dataset.cc)
target_include_directories(nerfvins_map_test_dataset PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_map_test_dataset
  PUBLIC NerfVins::sdk PRIVATE NerfVins::sensor opencv_imgcodecs opencv_imgproc)

nerfvins_add_test(map_unit_test
  SOURCES map_unit_test.cc
  DEPS NerfVins::map)

# Builds maps through the plugin host with renderer_keyframe (tiny dataset)
# and renderer_mesh (a dataset from the simulator, when NerfVins::sim exists).
set(_map_build_deps NerfVins::map nerfvins_map_test_dataset NerfVins::sensor
    nlohmann_json::nlohmann_json opencv_imgcodecs yaml-cpp)
if(TARGET nerfvins_sim)
  list(APPEND _map_build_deps NerfVins::sim)
endif()
nerfvins_add_test(map_build_test
  SOURCES map_build_test.cc
  DEPS ${_map_build_deps}
  LABELS integration
  TIMEOUT 600)
nerfvins_add_test(map_cli_test
  SOURCES map_cli_test.cc
  DEPS NerfVins::map nerfvins_map_test_dataset opencv_imgcodecs
  LABELS integration)
if(TARGET map_build_test)
  if(TARGET nerfvins_sim)
    target_compile_definitions(map_build_test PRIVATE NERFVINS_MAP_TEST_HAS_SIM=1)
  endif()
  add_dependencies(map_build_test nerfvins-map)
  add_dependencies(map_cli_test nerfvins-map)
  target_compile_definitions(map_cli_test PRIVATE NERFVINS_MAP_EXE="$<TARGET_FILE:nerfvins-map>")
endif()
