# renderer_nerf: multiresolution hash-grid radiance field (plugin "nerf").
#
#   nerfvins_renderer_nerf_core   static library with the model, training and
#                                 rendering (tests and benchmarks call it directly)
#   libnerfvins_renderer_nerf.so  the plugin (C ABI v1)
#   nerfvins-nerf                 CLI: synthetic scenes, LLFF conversion, train, render
set(_nerf_core_sources
  baked_field.cc build_map.cc field_renderer.cc hash_grid.cc image_metrics.cc keyframes.cc mlp.cc model_file.cc
  nerf_model.cc nerf_options.cc occupancy_grid.cc scene_space.cc simd_kernels.cc trainer.cc
  volume_render.cc)
nerfvins_add_library(renderer_nerf_core
  SOURCES ${_nerf_core_sources}
  PUBLIC_DEPS NerfVins::sdk Eigen3::Eigen opencv_core opencv_imgproc Threads::Threads
  PRIVATE_DEPS opencv_imgcodecs yaml-cpp)
# Symbols of the core stay inside the plugin .so (only the entry point is exported).
set_target_properties(nerfvins_renderer_nerf_core PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

nerfvins_add_plugin(renderer_nerf SOURCES plugin.cc DEPS NerfVins::renderer_nerf_core)
target_include_directories(nerfvins_renderer_nerf PRIVATE ${PROJECT_SOURCE_DIR})
target_link_options(nerfvins_renderer_nerf PRIVATE -Wl,--exclude-libs,ALL)

# Analytic test scene shared by the tests, the benchmarks and the CLI.
nerfvins_add_library(renderer_nerf_synthetic
  SOURCES synthetic_scene.cc
  PUBLIC_DEPS NerfVins::renderer_nerf_core
  PRIVATE_DEPS opencv_imgcodecs)

nerfvins_add_library(renderer_nerf_tool
  SOURCES nerf_tool.cc llff.cc
  PUBLIC_DEPS NerfVins::renderer_nerf_core NerfVins::renderer_nerf_synthetic
  PRIVATE_DEPS opencv_imgcodecs yaml-cpp)
nerfvins_add_executable(nerfvins-nerf SOURCES nerf_tool_main.cc DEPS NerfVins::renderer_nerf_tool CLI11::CLI11)

# --- tests (CI runs ctest -LE slow) ---
nerfvins_add_test(renderer_nerf_math_test
  SOURCES hash_grid_test.cc mlp_test.cc scene_space_test.cc volume_render_test.cc
  DEPS NerfVins::renderer_nerf_core)
nerfvins_add_test(renderer_nerf_io_test
  SOURCES model_file_test.cc keyframes_test.cc options_test.cc image_metrics_test.cc
  DEPS NerfVins::renderer_nerf_core NerfVins::renderer_nerf_synthetic opencv_imgcodecs)
nerfvins_add_test(renderer_nerf_train_test
  SOURCES train_test.cc
  DEPS NerfVins::renderer_nerf_core NerfVins::renderer_nerf_synthetic
  TIMEOUT 600)
nerfvins_add_test(renderer_nerf_plugin_test
  SOURCES plugin_test.cc
  DEPS NerfVins::renderer_nerf_synthetic NerfVins::plugin_contract NerfVins::sdk ${CMAKE_DL_LIBS}
  TIMEOUT 600)
if(TARGET renderer_nerf_plugin_test)
  add_dependencies(renderer_nerf_plugin_test nerfvins_renderer_nerf)
endif()
# Against renderer_mesh at the same pose (keyframes rendered by the mesh plugin).
nerfvins_add_test(renderer_nerf_mesh_test
  SOURCES mesh_compare_test.cc
  DEPS NerfVins::renderer_nerf_core NerfVins::plugin_host nerfvins_renderer_mesh_testscene opencv_imgcodecs
       opencv_imgproc
  TIMEOUT 600)
if(TARGET renderer_nerf_mesh_test)
  add_dependencies(renderer_nerf_mesh_test nerfvins_renderer_mesh)
endif()
nerfvins_add_test(renderer_nerf_llff_test
  SOURCES llff_test.cc
  DEPS NerfVins::renderer_nerf_tool
  LABELS integration slow
  TIMEOUT 1800)

# --- benchmarks ---
nerfvins_add_bench(renderer_nerf_bench_render
  SOURCES bench_render.cc
  DEPS NerfVins::renderer_nerf_core NerfVins::renderer_nerf_synthetic)
