# tools/run: the estimator offline over an ASL dataset (nerfvins-run).
nerfvins_add_library(run
  SOURCES run.cc
  PUBLIC_DEPS NerfVins::localizer NerfVins::estimator NerfVins::sensor NerfVins::sdk
  PRIVATE_DEPS NerfVins::session NerfVins::plugin_host NerfVins::map nlohmann_json::nlohmann_json
    opencv_imgcodecs)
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
  # The map update end to end (issue 4): simulated segment + mesh map, the
  # flaky test renderer, descriptor swap by preset.
  # (tools/map is added after this folder: NerfVins::map resolves at generate time.)
  nerfvins_add_test(map_run_test SOURCES map_run_test.cc
    DEPS NerfVins::run NerfVins::sim NerfVins::eval NerfVins::map LABELS integration TIMEOUT 900)
  if(TARGET map_run_test)
    foreach(_p nerfvins_renderer_mesh nerfvins_descriptor_orb nerfvins_descriptor_akaze
               nerfvins_testing_plugins)
      if(TARGET ${_p})
        add_dependencies(map_run_test ${_p})
      endif()
    endforeach()
  endif()
  foreach(_t run_sim_test run_sim_long_test)
    if(TARGET ${_t} AND TARGET nerfvins_renderer_mesh)
      add_dependencies(${_t} nerfvins_renderer_mesh)
    endif()
  endforeach()
endif()
