# tools/run: the estimator offline over an ASL dataset (nerfvins-run).
nerfvins_add_library(run
  SOURCES run.cc
  PUBLIC_DEPS NerfVins::map_updater NerfVins::estimator NerfVins::sensor NerfVins::util
  PRIVATE_DEPS NerfVins::plugin_host NerfVins::map nlohmann_json::nlohmann_json opencv_imgcodecs)
nerfvins_add_executable(nerfvins-run SOURCES main.cc DEPS NerfVins::run CLI11::CLI11)
nerfvins_add_test(run_test SOURCES run_test.cc DEPS NerfVins::run LABELS integration TIMEOUT 600)

# Full pipeline (simulator -> estimator -> evaluator): a 6 s segment in the
# quick suite, 20 s in the slow one. Needs the mesh renderer plugin.
if(TARGET nerfvins_sim AND TARGET nerfvins_eval)
  nerfvins_add_test(run_sim_test SOURCES run_sim_test.cc
    DEPS NerfVins::run NerfVins::sim NerfVins::eval LABELS integration TIMEOUT 900)
  nerfvins_add_test(run_sim_long_test SOURCES run_sim_test.cc
    DEPS NerfVins::run NerfVins::sim NerfVins::eval LABELS integration slow TIMEOUT 3600)
  if(TARGET run_sim_long_test)
    target_compile_definitions(run_sim_long_test PRIVATE NV_SIM_SECONDS=20.0)
  endif()
  foreach(_t run_sim_test run_sim_long_test)
    if(TARGET ${_t} AND TARGET nerfvins_renderer_mesh)
      add_dependencies(${_t} nerfvins_renderer_mesh)
    endif()
  endforeach()
endif()
