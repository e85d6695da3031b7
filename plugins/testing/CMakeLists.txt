# Test plugins: built into the plugin directory with the tests, never
# installed. Each breaks one rule of the ABI contract (or, for "stub" and
# "testgrid", keeps all of them) so the plugin host's errors can be tested.
if(NOT NERFVINS_BUILD_TESTS)
  return()
endif()

set(_test_plugins
  renderer_abi99 renderer_failcreate renderer_nosymbol renderer_futureabi
  renderer_wrongkind renderer_wrongname renderer_missingfn renderer_stub)
foreach(_p ${_test_plugins})
  nerfvins_add_plugin(${_p} SOURCES ${_p}.cc NO_INSTALL)
  target_include_directories(nerfvins_${_p} PRIVATE ${PROJECT_SOURCE_DIR})
endforeach()
nerfvins_add_plugin(descriptor_testgrid SOURCES descriptor_testgrid.cc DEPS yaml-cpp NO_INSTALL)
list(APPEND _test_plugins descriptor_testgrid)
# "flaky": a correct renderer that fails every N-th render and/or is slow
# (map-update robustness tests).
nerfvins_add_plugin(renderer_flaky SOURCES renderer_flaky.cc DEPS yaml-cpp NO_INSTALL)
target_include_directories(nerfvins_renderer_flaky PRIVATE ${PROJECT_SOURCE_DIR})
list(APPEND _test_plugins renderer_flaky)

# One target that builds them all; tests that load them depend on it.
set(_targets)
foreach(_p ${_test_plugins})
  list(APPEND _targets nerfvins_${_p})
endforeach()
add_custom_target(nerfvins_testing_plugins)
add_dependencies(nerfvins_testing_plugins ${_targets})
if(TARGET plugin_host_test)
  add_dependencies(plugin_host_test nerfvins_testing_plugins)
endif()
