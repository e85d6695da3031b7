# renderer_mesh: CPU rasterizer of textured triangle scenes -> libnerfvins_renderer_mesh.so
#
# The rendering code is a static library (hidden visibility, PIC) so that the
# plugin and the unit tests share it; the plugin exports only its entry point
# (--exclude-libs keeps the symbols of the static libraries it links hidden).
add_library(nerfvins_renderer_mesh_core STATIC
  lighting.cc mesh_options.cc obj_loader.cc rasterizer.cc scene.cc texture.cc)
set_target_properties(nerfvins_renderer_mesh_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(nerfvins_renderer_mesh_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_renderer_mesh_core
  PUBLIC NerfVins::sdk opencv_core Threads::Threads
  PRIVATE yaml-cpp opencv_imgcodecs opencv_imgproc)

nerfvins_add_plugin(renderer_mesh SOURCES plugin.cc DEPS nerfvins_renderer_mesh_core yaml-cpp)
target_include_directories(nerfvins_renderer_mesh PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(nerfvins_renderer_mesh PRIVATE -Wl,--exclude-libs,ALL)

# Scene writer shared by the tests and the benchmark (writes OBJ + PNG + scene.yaml).
add_library(nerfvins_renderer_mesh_testscene STATIC test_scene.cc)
target_include_directories(nerfvins_renderer_mesh_testscene PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(nerfvins_renderer_mesh_testscene
  PUBLIC NerfVins::sdk opencv_core PRIVATE opencv_imgcodecs)

nerfvins_add_test(renderer_mesh_unit_test
  SOURCES obj_loader_test.cc scene_test.cc rasterizer_test.cc lighting_test.cc
  DEPS nerfvins_renderer_mesh_core nerfvins_renderer_mesh_testscene opencv_imgcodecs)

nerfvins_add_test(renderer_mesh_test
  SOURCES renderer_mesh_test.cc
  DEPS NerfVins::plugin_host NerfVins::plugin_contract nerfvins_renderer_mesh_testscene
       opencv_imgproc yaml-cpp
  LABELS integration)
if(TARGET renderer_mesh_test)
  add_dependencies(renderer_mesh_test nerfvins_renderer_mesh)
endif()
if(TARGET plugin_host_test)
  add_dependencies(plugin_host_test nerfvins_renderer_mesh)
endif()

# Through the plugin's C ABI (dlopen), with the SDK only.
nerfvins_add_bench(bench_renderer_mesh
  SOURCES bench_renderer_mesh.cc
  DEPS NerfVins::sdk nerfvins_renderer_mesh_testscene ${CMAKE_DL_LIBS})
if(TARGET bench_renderer_mesh)
  add_dependencies(bench_renderer_mesh nerfvins_renderer_mesh)
  target_compile_definitions(bench_renderer_mesh PRIVATE
    NERFVINS_MESH_PLUGIN="$<TARGET_FILE:nerfvins_renderer_mesh>")
endif()
