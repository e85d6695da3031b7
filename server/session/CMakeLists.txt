# Opening a session (preset + calibration + map + plugin host -> Localizer):
# the one opener of nerfvins-run and the server. Above plugin_host, below
# service and the tools.
nerfvins_add_library(session
  SOURCES session_opener.cc
  PUBLIC_DEPS NerfVins::localizer NerfVins::plugin_host NerfVins::sensor NerfVins::sdk)
nerfvins_add_test(session_opener_test SOURCES session_opener_test.cc DEPS NerfVins::session)
# The opener's test loads plugins/testing (added after server/): depend on it
# once the whole tree is known.
function(_nerfvins_session_test_deps)
  if(TARGET session_opener_test AND TARGET nerfvins_testing_plugins)
    add_dependencies(session_opener_test nerfvins_testing_plugins)
  endif()
endfunction()
cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL _nerfvins_session_test_deps)
