# End to end through the real binaries: nerfvins-sim data (RunSim) ->
# nerfvins-client stream -> nerfvins-server (lossless) == nerfvins-run (tools/run).
if(TARGET nerfvins_sim AND TARGET nerfvins_run AND TARGET nerfvins-server AND TARGET nerfvins-client)
  nerfvins_add_test(service_stream_e2e_test SOURCES stream_e2e_test.cc
    DEPS NerfVins::sim NerfVins::run NerfVins::sensor nerfvins_service_process_util
    LABELS e2e TIMEOUT 300)
  if(TARGET service_stream_e2e_test)
    add_dependencies(service_stream_e2e_test nerfvins-server nerfvins-client)
    if(TARGET nerfvins_renderer_mesh)
      add_dependencies(service_stream_e2e_test nerfvins_renderer_mesh)
    endif()
  endif()
endif()
